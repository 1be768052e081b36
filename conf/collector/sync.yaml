# @package _global_
# One batched env in the learner process.
collector: sync
workers: 1
