# @package _global_
# Paper preset (appendix Table 1): 2000 decisions per epoch, 80 full-batch iterations each for
# policy and value, lr 3e-4 / 1e-3, about 1100 epochs (the paper's ~10 h on a GPU workstation).
num_envs: 20
frames_per_batch: 2000
total_frames: 2200000
max_wall_time: null
policy_lr: 3.0e-4
value_lr: 1.0e-3
policy_iters: 80
value_iters: 80
minibatch_size: 0
