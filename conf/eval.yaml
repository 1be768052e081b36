# afst-eval: the paper's Table II on fixed episodes (scenario + seed fix every episode).
# Examples:  afst-eval                                   (AFST, shipped checkpoint, 5 scenarios x 500)
#            afst-eval method=dwa scenarios=[sparse,dense] episodes=100
#            afst-eval scenario=from_map map=path/to/map.yaml start=[x,y,yaw] goal=[x,y]
#            afst-eval scenario=from_map map=path/to/map.yaml tasks=path/to/tasks.csv
method: afst
checkpoint: checkpoints/afst.pt  # ignored by dwa
scenarios: [sparse, dense, spiral, zigzag, hybrid]
scenario: null  # a single scenario (e.g. from_map) instead of the list
episodes: 500
mode: mode1
max_decisions: null  # decisions before an episode times out (null: the env's, 200 in Mode1; GO-DWA: sub-goals)
collision_check: arc  # arc: contact along the executed arc; end: at the end pose only (the authors' img_env)
max_sim_time: null  # also time out after this much simulated time [s] (null: no time limit)
seed: 100000  # test stream; training uses 1000 * seed + worker, validation 10000
num_envs: 100  # robots evaluated in one batch
sample: false  # true: sample actions instead of the policy mean
precision: fp32  # fp32 | bf16: the policy network in bf16 autocast (whatever the checkpoint trained in)
figures: 3  # trajectory figures per scenario (first episodes)
output_dir: outputs/eval/${method}
map: null
resolution: 0.05  # [m/px] for a plain image map
start: null
goal: null
tasks: null
threads: 0  # torch threads (0 = all cores; the choice is printed at start-up)
dwa: {}  # DWA's settings: afst_rl.baselines.dwa.DWAConfig (its defaults); override as dwa.predict_time=2.0
hydra:
  run:
    dir: ${output_dir}
  output_subdir: null
  job:
    chdir: false
