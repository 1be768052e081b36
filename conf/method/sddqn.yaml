# @package _global_
# SDDQN baseline: semi-Markov double DQN over 45 discrete (v, omega, d) actions,
# target r + gamma^tau Q_target(s', argmax_a Q(s', a)).
method: sddqn
algorithm: dqn
action:
  kind: discrete
estimator: td0
gamma: 0.975
frames_per_batch: 1024
replay_size: 50000
batch_size: 256
updates_per_batch: 16
q_lr: 3.0e-4
eps_init: 1.0
eps_end: 0.05
eps_frames: 400000
target_tau: 0.005
