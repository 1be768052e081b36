# @package _global_
# Paper preset on Ray workers: the paper's 20 robots split over the workers (see paper_multisync).
num_envs: 10
