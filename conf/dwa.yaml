# DWA baseline (paper Sec. V-B-2): Dynamic Window Approach with a fixed forward simulation time
# of 3 s. Plain values mirroring afst_rl.baselines.dwa.DWAConfig (tests/test_dwa.py keeps the two
# equal); afst-eval passes dwa.<field>=value overrides as DWAConfig(**kwargs), e.g.
#   afst-eval method=dwa scenarios=[sparse,dense] episodes=200 dwa.predict_time=2.0
# Measured with these values (seed 100000, 200 episodes, mode1): success 0.97 sparse, 0.97 dense.

# limits (TurtleBot 2 of the paper)
max_lin_vel: 0.6  # v_m [m/s]
max_ang_vel: 0.9  # omega_m [rad/s]
max_lin_acc: 1.0  # [m/s^2], the window reaches +-max_lin_acc * control_period
max_ang_acc: 2.0  # [rad/s^2]

# sampling and prediction
v_samples: 11  # translational velocities sampled in the window (ends included)
w_samples: 21  # rotational velocities sampled in the window
predict_time: 3.0  # fixed forward simulation time of every sample [s] (the paper's FST)
sim_dt: 0.1  # time step of the predicted trajectories [s]
control_period: 0.4  # each command is executed this long, then DWA replans [s] (200 decisions = 80 s)

# safety
robot_radius: 0.17  # [m]
safety_margin: 0.08  # predictions must keep radius + margin from every obstacle cell [m]
shadow_range: 1.0  # unknown cells ahead closer than this count as obstacles [m] (0: returns only)
shadow_offset: 0.125  # a shadow cell stands for a return up to this much nearer [m]

# score = heading + clearance + speed + goal progress, each normalised to [0, 1] (progress [-1, 1])
heading_weight: 1.0  # end heading faces the goal
clearance_weight: 0.8  # (clearance - radius) / clearance_cap
velocity_weight: 2.0  # v / max_lin_vel
distance_weight: 1.0  # goal distance decrease / (max_lin_vel * predict_time)
clearance_cap: 1.0  # clearance beyond which the clearance score saturates [m]

# misc
goal_tolerance: 0.3  # a prediction passing this close to the goal counts as reaching it [m]
stuck_velocity: 0.02  # best v below this while nearly at rest (and |w| < max_ang_vel / 2): turn on the spot [m/s]
map_extent: 6.0  # side of the local map [m] (48 cells of 0.125 m)
