# @package _global_
# Reproduce the paper's Tables II and III, the tau_TP sweep (appendix E) and the learning curves
# (issue 10): every method trains on sparse with the same budget, 2 M decisions with 10 + 10
# policy / value passes per epoch (the AFST recipe of runs/escape/C_10x10), validated every 10
# epochs. resume=auto makes each sweep resumable: run a killed sweep's command again and its
# finished jobs are skipped, the interrupted one continues from its last.pt, the rest start.
# Each job writes to multirun/reproduce/<its overrides>, e.g. multirun/reproduce/method=camdrl,seed=1
# (experiment=, threads=, progress=, resume= and snapshot_every= are left out of the folder name, so that
# typing resume=auto on the command line continues the same folder rather than starting a new one).
#
#   AFST, 3 seeds:          afst-train -m +experiment=reproduce seed=0,1,2
#   ablations, 2 seeds:     afst-train -m +experiment=reproduce ablation=elu,tp,egae,smdp seed=0,1
#   CAMDRL, SDDQN, 2 seeds: afst-train -m +experiment=reproduce method=camdrl,sddqn seed=0,1
#   GO-DWA, until its validation SR stops improving:
#                           afst-train -m +experiment=reproduce method=go_dwa patience=10
#   tau_TP sweep:           afst-train -m +experiment=reproduce action.tau_tp=0.1,0.2,0.8
#                           (tau_TP = 0.4 s is AFST seed 0, folder seed=0)
#
# Then the tables, the curves and the claims: .venv/bin/python experiments/reproduce.py
# SDDQN keeps its own settings (conf/method/sddqn.yaml) and drops the PPO passes below.
defaults:
  - override /preset: cpu
total_frames: 2000000
max_wall_time: null  # [s] the budget is decisions, not time
policy_iters: 10
value_iters: 10
eval_every: 10  # epochs
resume: auto
hydra:
  sweep:
    dir: multirun/reproduce
    subdir: ${hydra.job.override_dirname}
  job:
    config:
      override_dirname:
        exclude_keys: [experiment, threads, progress, resume, snapshot_every]
