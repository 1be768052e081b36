"""Objectives: SMDP advantage estimators (EGAE and ablations) for torchrl's ClipPPOLoss."""

from afst_rl.objectives.egae import EGAE, ESTIMATORS, SMDPTD0, make_estimator

__all__ = ["EGAE", "SMDPTD0", "ESTIMATORS", "make_estimator"]
