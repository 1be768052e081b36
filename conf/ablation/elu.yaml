# @package _global_
# -ELU: ReLU instead of the modified ELU in the TP-space transform.
ablation: elu
action:
  activation: relu
