# @package _global_
# CPU preset: many robots per env, small minibatches, few passes; about 1 h on 2 cores.
num_envs: 128
frames_per_batch: 4096
total_frames: 6000000
max_wall_time: 4800  # [s]
policy_lr: 3.0e-4
value_lr: 1.0e-3
policy_iters: 3
value_iters: 3
minibatch_size: 1024
