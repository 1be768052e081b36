# @package _global_
# Paper preset with DPPO workers: the paper's 20 robots split over the workers (2000 decisions
# per epoch must divide into num_envs * workers rows; the collector default of 64 does not).
num_envs: 10
