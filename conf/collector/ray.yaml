# @package _global_
# torchrl's RayCollector (pip install -e '.[ray]'): workers may live on other machines.
collector: ray
workers: 2
num_envs: 64
