# afst-eval: the paper's Table II on fixed episodes (scenario + seed fix every episode).
# Examples:  afst-eval                                   (AFST, shipped checkpoint, 5 scenarios x 500)
#            afst-eval method=dwa scenarios=[sparse,dense] episodes=100
#            afst-eval scenario=from_map map=path/to/map.yaml start=[x,y,yaw] goal=[x,y]
#            afst-eval scenario=from_map map=path/to/map.yaml tasks=path/to/tasks.csv
#            afst-eval backend=robot scenarios=[scatter1,scatter2,box_spiral,box_zigzag] episodes=100
method: afst
checkpoint: checkpoints/afst.pt  # ignored by dwa
label: ${method}  # the policy's name in the tables, progress bars, figure titles and the default output folder; e.g. label=afst-general
scenarios: [sparse, dense, spiral, zigzag, hybrid, spiral_narrow]  # the paper's five (the average) and, beside them, the narrow spiral of the first reproduction
scenario: null  # a single scenario (e.g. from_map) instead of the list
episodes: 500
mode: mode1
max_decisions: null  # decisions before an episode times out (null: the env's, 200 in Mode1; GO-DWA: sub-goals)
collision_check: arc  # arc: contact along the executed arc; end: at the end pose only (the authors' img_env)
max_sim_time: null  # also time out after this much simulated time [s] (null: no time limit)
seed: 100000  # test stream; training uses 1000 * seed + worker, validation 10000
num_envs: 100  # robots evaluated in one batch
sample: false  # true: sample actions instead of the policy mean
precision: fp64  # fp64: float64 forward, float32 actions, the same episodes on every CPU (docs/reproducibility.md); fp32 | bf16 (autocast): faster, the episodes depend on the CPU's kernels
figures: 3  # trajectory figures per scenario (first episodes)
output_dir: outputs/eval/${label}
map: null
resolution: 0.05  # [m/px] for a plain image map
start: null
goal: null
tasks: null
threads: 1  # torch threads (0 = all cores; 1 gives the same table on any core count, docs/commands.md)
crowd: null  # moving people per robot: null (the scenario's own: 8 in dynamic, none elsewhere), a count, or {count: 8, radius: [0.2, 0.3], speed: [0.3, 1.2]}
dwa: {}  # DWA's settings: afst_rl.baselines.dwa.DWAConfig (its defaults); override as dwa.predict_time=2.0
backend: sim  # sim: the simulator's own observation and steps (Table II); robot: the closed loop a robot runs (docs/robot.md)
# backend=robot: laser scans -> Planner (or DWA, GO-DWA) -> base, at a fixed rate, with faults.
# Its timeout: max_sim_time (null: 80 s = 200 x tau_TP) and max_decisions (null: 200 in Mode1, none in Mode2).
robot:
  tick: 0.05  # [s] control period (20 Hz: TurtleBot's velocity smoother)
  hold: tick  # tick: a command lasts whole ticks (a real loop); exact: exactly d, as the simulator's Mode1 (needs latency=0, deadline=inf)
  control_interval: 0.1  # [s] Mode2's replanning interval (the paper's)
  max_duration: 4.0  # [s] longest d the base holds
  laser:  # Hokuyo UTM-30LX (the paper's laser)
    fov_deg: 270.0  # [deg]
    beams: 1081  # 0.25 deg steps
    centred: false  # false: readings at both ends of the fov (a scanner); true: at sector centres (the simulator's laser)
    range_min: 0.1  # [m]
    range_max: 30.0  # [m]
  faults:  # null: the preset's value; each fault's "off" value is 0 (deadline: inf). Sources: docs/robot.md
    preset: realistic  # realistic | off
    range_noise: null  # [m] sigma of Gaussian range noise (realistic: 0.01, UTM-30LX +-30 mm as 3 sigma)
    dropout: null  # probability a reading is lost, +inf (realistic: 0.01, estimate)
    spurious: null  # probability of a spurious short return (realistic: 1e-4, estimate)
    latency: null  # [s] age of the scan the planner gets, whole ticks (realistic: 0.05, estimate)
    lag: null  # [s] first-order velocity tracking time constant (realistic: 0.2, estimate)
    v_noise: null  # [m/s] sigma of executed-velocity noise (realistic: 0.01, estimate)
    w_noise: null  # [rad/s] (realistic: 0.02, estimate)
    deadline: null  # [s] a decision computed for longer is late (realistic: 0.05, one tick)
    clock: null  # model: the seeded compute-time model meets the deadline (reproducible); wall: measured time
    compute_time: null  # [s] the model's base compute time (realistic: 0.003, estimate)
    compute_jitter: null  # [s] mean of its exponential jitter (realistic: 0.001, estimate)
    stall: null  # probability of a stall (realistic: 0.01, estimate)
    stall_time: null  # [s] a stall's length (realistic: 0.08, estimate)
hydra:
  run:
    dir: ${output_dir}
  output_subdir: null
  job:
    chdir: false
