# @package _global_
# -SMDP: a lifted MDP: ordinary GAE with gamma = 0.99 per decision, durations ignored.
ablation: smdp
estimator: gae
gamma: 0.99
