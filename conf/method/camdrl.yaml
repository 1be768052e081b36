# @package _global_
# CAMDRL baseline: policy outputs (v, omega), fixed action duration 0.4 s, ordinary GAE.
method: camdrl
action:
  kind: fixed
  fixed_duration: 0.4
estimator: gae
gamma: 0.99
