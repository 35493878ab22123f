"""Tuning the baselines (docs/fair-comparisons.md): one fixed Optuna budget per preset on env1, every trial an MLflow
run of its own experiment, the best values written as the preset ``tuned_<preset>``.

``space`` (what is searched), ``protocol`` (the budget, the objective and its penalty, the seeded sampler), ``study``
(the trials, resumable from the store), ``output`` (conf/algorithm/tuned_<preset>.yaml). Entry point:
``python -m pipelines.tune``. Nothing happens at import.
"""
