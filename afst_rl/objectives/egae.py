"""Advantage estimators for the SMDP (paper Sec. III-D): EGAE and the ablation estimators.

EGAE: ``A_i = delta_i + lambda gamma^{tau_i} A_{i+1}`` with
``delta_i = r_i + gamma^{tau_i} V(s_{i+1}) - V(s_i)``, gamma per second and tau_i the executed
duration of decision i, read from ``("next", "duration")``. It is torchrl's GAE with the
per-step discount raised to the duration (``steps_to_next_obs``), on the loop path.
"""

from __future__ import annotations

from torchrl.objectives.value import GAE, TD0Estimator

from afst_rl import keys

ESTIMATORS = ("egae", "td0", "gae")
DURATION_KEY = (keys.NEXT, keys.DURATION)


class EGAE(GAE):
    """Extended GAE for SMDPs: torchrl GAE with gamma^tau per decision.

    Args:
        gamma: discount per second. Defaults to 0.975 (about 0.99 per 0.4 s).
        lmbda: GAE lambda. Defaults to 0.95.
        value_network: the critic (writes ``state_value``).
        duration_key: key of the executed duration tau [s]. Defaults to ("next", "duration").
        **kwargs: passed to :class:`torchrl.objectives.value.GAE`.
    """

    def __init__(
        self,
        *,
        gamma: float = 0.975,
        lmbda: float = 0.95,
        value_network,
        duration_key=DURATION_KEY,
        **kwargs,
    ) -> None:
        kwargs.setdefault("vectorized", False)  # the vectorised path is slow with a tensor gamma
        super().__init__(gamma=gamma, lmbda=lmbda, value_network=value_network, **kwargs)
        self.set_keys(steps_to_next_obs=duration_key)


class SMDPTD0(TD0Estimator):
    """-EGAE ablation: TD(0) in the SMDP, ``A_i = r_i + gamma^{tau_i} V(s_{i+1}) - V(s_i)``."""

    def __init__(
        self, *, gamma: float = 0.975, value_network, duration_key=DURATION_KEY, **kwargs
    ) -> None:
        super().__init__(gamma=gamma, value_network=value_network, **kwargs)
        self.set_keys(steps_to_next_obs=duration_key)


def make_estimator(kind: str, value_network, gamma: float, lmbda: float = 0.95, **kwargs):
    """Build the advantage estimator of the AFST pipeline or one of its ablations.

    Args:
        kind: "egae" (AFST), "td0" (-EGAE: TD(0) with gamma^tau) or "gae" (-SMDP and CAMDRL:
            ordinary GAE, gamma per decision, durations ignored).
        gamma: per second for "egae"/"td0", per decision for "gae".
    """
    # One plain call of the value network per input (obs, next obs): torchrl's default vmap over
    # the two cannot run the channels-last CNN, and a loop is no slower on CPU.
    kwargs.setdefault("deactivate_vmap", True)
    if kind == "egae":
        return EGAE(gamma=gamma, lmbda=lmbda, value_network=value_network, **kwargs)
    if kind == "td0":
        return SMDPTD0(gamma=gamma, value_network=value_network, **kwargs)
    if kind == "gae":
        return GAE(
            gamma=gamma, lmbda=lmbda, value_network=value_network, vectorized=False, **kwargs
        )
    raise ValueError(f"unknown advantage estimator {kind!r}; choose one of {ESTIMATORS}")
