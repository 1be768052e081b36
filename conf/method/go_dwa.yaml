# @package _global_
# GO-DWA baseline: PPO picks a sub-goal in the local map (radius <= 2.5 m, any bearing); DWA
# drives towards it for up to 5 control periods of 0.4 s. Ordinary GAE per decision.
method: go_dwa
action:
  kind: subgoal
  subgoal_steps: 5
  subgoal_radius: 2.5
estimator: gae
gamma: 0.99
num_envs: 64
frames_per_batch: 2048
