# The authors' released layout (img_env / DDRL4NAV, read 2026-12-16; facts, not their code):
# conv 3 x 3 stride 1 with 64 / 128 / 256 channels, each ReLU + 2 x 2 max-pool (48 -> 6),
# FC 9216 -> 512, the goal features concatenated (no goal MLP), 512 + 5 -> 512, 512 -> 512,
# linear head. About 200x today's multiply-adds; train it with precision=bf16 on AMX CPUs.
channels: [64, 128, 256]
kernels: [3, 3, 3]
stride: 1
pool: 2
map_hidden: 512
hidden: 512
hidden_layers: 2
goal_hidden: 0
map_size: 48
trail: false
goal_frames: 1  # 3: also read the goal's (x, y, yaw) at the two previous decisions (the authors' state vector)
