# Mid-size network, between today's and the authors': conv 32 / 64 / 64 channels, kernels
# 5 / 3 / 3, stride 2, one fused layer 2304 + 64 -> 256. About 8x today's multiply-adds.
channels: [32, 64, 64]
kernels: null
stride: 2
pool: 1
map_hidden: 0
hidden: 256
hidden_layers: 1
goal_hidden: 64
map_size: 48
trail: false
goal_frames: 1  # 3: also read the goal's (x, y, yaw) at the two previous decisions (the authors' state vector)
