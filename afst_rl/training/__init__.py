"""Training: PPO with EGAE over TorchRL collectors, checkpoints, loggers."""
