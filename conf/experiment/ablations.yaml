# @package _global_
# The paper's Table III sweep:  afst-train -m +experiment=ablations
defaults:
  - override /preset: cpu
hydra:
  sweeper:
    params:
      ablation: none,elu,egae,smdp,tp
      seed: 0,1
