# @package _global_
# -EGAE: TD(0) advantage in the SMDP (gamma^tau, lambda = 0).
ablation: egae
estimator: td0
