# @package _global_
# -2D-to-3D: the policy outputs (v, omega, d) directly, squashed into the limits.
ablation: tp
action:
  kind: direct3d
  min_duration: 0.1
  max_duration: 2.0
