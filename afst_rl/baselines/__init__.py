"""Classical baselines of the paper (Sec. V-B-2), batched over robots like the environment."""

from afst_rl.baselines.dwa import DWAConfig, DWAPolicy

__all__ = ["DWAConfig", "DWAPolicy"]
