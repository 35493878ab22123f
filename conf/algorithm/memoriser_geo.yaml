# Control, not a method: the one-step memoriser, oracle-informed (the geodesic reward, gamma 0, alpha 1).
# Control, not a method (docs/fair-comparisons.md): the one-step memoriser, ORACLE-INFORMED (information class
# oracle). q with the geodesic reward of R, -k_d times the planner's cost-to-go d(s', goal) (the distance field,
# computed before episode 1), gamma 0 (Eq. 10 with C_gamma = k_gamma = 0: no bootstrapping) and alpha 1, so that
# Q(s, a) is the last reward seen for (s, a): no credit assignment at all. It shows what the oracle's reward gives
# by itself; an oracle-informed method is worth its information only where it beats this.
defaults:
  - q
  - _self_
name: memoriser_geo
alpha: 1.0
gamma: 0.0
distance_reward:
  enabled: true
  metric: geodesic
  C_gamma: 0.0
  k_gamma: 0.0
