# Today's CPU network (the default): conv 8 / 16 / 16 channels, kernels 5 / 3 / 3, stride 2,
# goal MLP 5 -> 64, one fused layer 576 + 64 -> 128. About 0.45 M multiply-adds per sample.
channels: [8, 16, 16]
kernels: null  # null: 5 for the first layer, 3 after
stride: 2
pool: 1  # max-pool size after each conv (1 = none)
map_hidden: 0  # FC over the flattened CNN output (0 = none)
hidden: 128
hidden_layers: 1
goal_hidden: 64  # 0: the goal features go straight into the fused layer
map_size: 48
trail: false  # true: also read the "trail" observation (breadcrumbs; not in the paper)
goal_frames: 1  # 3: also read the goal's (x, y, yaw) at the two previous decisions (the authors' state vector)
