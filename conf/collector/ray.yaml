# @package _global_
# torchrl's RayCollector (pip install -e '.[ray]'): workers may live on other machines.
# ray_address: null starts a local Ray cluster; "auto" joins the one `ray start` made on this
# machine; "host:port" joins that head node (README: Training across machines with Ray).
collector: ray
workers: 2
num_envs: 64
ray_address: null
