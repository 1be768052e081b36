"""TensorDict key names shared by every stage of the pipeline (one place, no scattered literals)."""

# Observations the policy sees.
LOCAL_MAP = "local_map"  # float [*, 1, 48, 48], egocentric occupancy levels (see sim.local_map)
GOAL = "goal"  # float [*, 2], goal (x forward, y left) in the robot frame [m]
TRAIL = "trail"  # float [*, 4], two breadcrumbs of the driven path in the robot frame [m]
# float [*, 3, 3]: (x [m], y [m], yaw to the goal [rad]) of the goal in the robot frame at this
# and the two previous decisions, newest first, zeros before the episode's start (the authors'
# stacked state vector; read by network.goal_frames > 1 policies)
GOAL_HISTORY = "goal_history"

# SMDP bookkeeping emitted by the environment.
DURATION = "duration"  # float [*, 1], executed time tau of the last decision [s]
ACTION = "action"
REWARD = "reward"
DONE = "done"
TERMINATED = "terminated"
TRUNCATED = "truncated"

# Per-robot episode information (observation spec entries, not fed to the networks).
POSE = "pose"  # float [*, 3], (x, y, theta) in the world frame [m, m, rad]
GOAL_WORLD = "goal_world"  # float [*, 2], goal in the world frame [m]
COLLISION = "collision"  # bool [*, 1], the last decision ended in contact
ARRIVAL = "arrival"  # bool [*, 1], the last decision ended within the goal radius
PATH_LENGTH = "path_length"  # float [*, 1], distance driven in this episode [m]
SIM_TIME = "sim_time"  # float [*, 1], simulated time elapsed in this episode [s]
DECISIONS = "decisions"  # int64 [*, 1], decisions taken in this episode
EPISODE = "episode"  # int64 [*, 1], index of the episode within the scenario's seeded stream

# Policy outputs.
ACTION_LOG_PROB = "action_log_prob"
LOC = "loc"
SCALE = "scale"
STATE_VALUE = "state_value"
ACTION_VALUE = "action_value"

NEXT = "next"

# gymnasium ``info`` names that differ from the TensorDict keys above. "episode" is not ours
# there: gymnasium's RecordEpisodeStatistics and SB3's Monitor write the episode statistics
# {"r", "l", "t"} under it, so our episode index travels as "episode_index".
INFO_EPISODE_INDEX = "episode_index"  # int, index of the episode within the seeded stream
INFO_IS_SUCCESS = "is_success"  # bool, arrival (SB3 reads it at episode end for its success rate)
