# @package _global_
# DPPO: MultiSyncCollector over worker processes, each with a batched env (cat_results=0).
collector: multisync
workers: 2
num_envs: 64
