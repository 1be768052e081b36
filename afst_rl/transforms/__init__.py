"""Policy-action transforms: TP-space (AFST), fixed duration (CAMDRL), direct 3-D (ablation)."""

from afst_rl.transforms.action import (
    ACTIVATIONS,
    Direct3D,
    FixedDuration,
    TPSpaceAction,
    modified_elu,
    tp_to_base,
)

__all__ = [
    "TPSpaceAction",
    "FixedDuration",
    "Direct3D",
    "modified_elu",
    "tp_to_base",
    "ACTIVATIONS",
]
