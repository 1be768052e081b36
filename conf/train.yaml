# afst-train: PPO + EGAE on the sparse scenario (paper Sec. IV-V).
# Groups: preset (cpu | paper), method (afst | camdrl), ablation (none | elu | egae | smdp | tp),
#         collector (sync | multisync | ray), logger (csv | tensorboard), network (small | mid | authors).
# Examples:  afst-train                      afst-train ablation=egae
#            afst-train -m ablation=none,elu,egae,smdp,tp seed=0,1
#            afst-train -m +experiment=reproduce seed=0,1,2   (issue 10; see conf/experiment/reproduce.yaml)
defaults:
  - preset: cpu
  - method: afst
  - ablation: none
  - collector: sync
  - logger: csv
  - network: small  # network architecture preset (small | mid | authors); network.<field>= to change one
  - optional preset_collector: ${preset}_${collector}  # e.g. robots per worker for paper + multisync
  - _self_

seed: 0
scenario: sparse
map: null  # scenario=from_map: a ROS map YAML (or a gray image) to train on
map_resolution: 0.05  # [m/px] of a gray-image map (a ROS YAML states its own)
tasks: null  # scenario=from_map: CSV of x,y,yaw,goal_x,goal_y rows (null: random reachable pairs)
episodes_per_layout: 8  # training envs: consecutive episodes on one drawn layout (1: a layout each)
init_from: null  # a checkpoint whose weights a fresh run starts from (fine-tuning); resume= continues a run
mode: mode1
resume: null  # path to a checkpoint (last.pt) to continue from, counters included; auto: continue
              # the job folder's last.pt if it has one, else start fresh (a rerun sweep resumes)
progress: true
threads: 0  # torch threads per process (0 = cores // concurrent processes; printed at start-up)
eval_every: 10
eval_episodes: 100
patience: 0  # stop after this many validations without a new best SR (0 = off)
eval_seed: 10000
checkpoint_every: 5
init_log_std: -0.5
init_loc: null
reward_scale: 0.01
lmbda: 0.95
clip_epsilon: 0.2
entropy_coeff: 0.0
max_grad_norm: 1.0
normalize_advantage: true
bootstrap_timeouts: true  # false: a timeout ends the return (no V(s') bootstrap), for the escape evidence
potential_shaping: false  # true: approach reward as epsilon_a (d - gamma^tau d'), potential-based
precision: fp32  # fp32 | bf16: the networks in bf16 autocast (AMX / AVX-512 BF16 CPUs), float32 master weights

hydra:
  run:
    dir: runs/${method}/${ablation}/seed${seed}
  sweep:
    dir: multirun/${method}
    subdir: ${ablation}/seed${seed}
  job:
    chdir: false
