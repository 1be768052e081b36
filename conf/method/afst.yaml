# @package _global_
# AFST: TP-space action (modified ELU + 2-D-to-3-D, Eq. 1-2) and EGAE (gamma per second).
method: afst
action:
  kind: tp
  activation: elu
  tau_tp: 0.4
estimator: egae
gamma: 0.975
