# @package algorithm
# Ladder rung 00: q. Use with algorithm=q.
name: ladder_00_q
