"""afst-train: the Hydra front end of :func:`afst_rl.training.train.train`."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"


def _override_keys(overrides: Sequence[str]) -> set[str]:
    """Top-level keys that command-line overrides set ("+a.b=1" -> "a"); Hydra's own skipped."""
    names = {o.lstrip("+~").split("=", 1)[0].split(".", 1)[0] for o in overrides}
    return names - {"hydra"}


def config_from_hydra(cfg, run_dir: str | None = None, overrides: Sequence[str] = ()):
    """Resolved Hydra config -> the plain config of its ``algorithm`` (PPOConfig or DQNConfig);
    library code never sees a DictConfig.

    conf/ composes one tree for every method, so it always holds the PPO settings and, for
    method=sddqn, the SDDQN ones; the chosen trainer's config drops the other's. A key that no
    trainer knows is an error, and so is one of the other trainer's keys set on the command line
    (``overrides``, e.g. ``method=sddqn policy_iters=5``), which would otherwise be ignored.
    """
    from omegaconf import OmegaConf

    from afst_rl.training.train import CONFIGS, config_class

    d = OmegaConf.to_container(cfg, resolve=True)
    d.pop("hydra", None)
    if run_dir is not None:
        d["run_dir"] = run_dir
    config_cls = config_class(d.get("algorithm", "ppo"))
    every_key = set().union(*(c.__dataclass_fields__ for c in CONFIGS.values()))
    unknown = sorted(set(d) - every_key)
    if unknown:
        raise ValueError(
            f"unknown training setting(s) {unknown}; see conf/train.yaml for the valid keys"
        )
    foreign = sorted((_override_keys(overrides) & set(d)) - set(config_cls.__dataclass_fields__))
    if foreign:
        raise ValueError(
            f"setting(s) {foreign} do not apply to algorithm={d.get('algorithm', 'ppo')!r} "
            f"({config_cls.__name__}); drop them or pick the method that uses them"
        )
    return config_cls.from_dict(d)


def main(argv: list[str] | None = None) -> int:
    import hydra
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import DictConfig

    from afst_rl.training.train import train

    if not CONF_DIR.is_dir():
        print(
            f"error: config folder {CONF_DIR} not found (install the project with pip install -e .)",
            file=sys.stderr,
        )
        return 2
    status = {"code": 0}

    @hydra.main(config_path=str(CONF_DIR), config_name="train", version_base="1.3")
    def _run(cfg: DictConfig) -> None:
        hydra_cfg = HydraConfig.get()
        try:
            tc = config_from_hydra(cfg, hydra_cfg.runtime.output_dir, hydra_cfg.overrides.task)
        except (ValueError, TypeError) as err:
            print(f"error: bad training config: {err}", file=sys.stderr)
            status["code"] = 2
            return
        result = train(tc)
        print(
            f"done: {result.get('epoch')} epochs, {result.get('frames')} decisions, {result.get('wall_time', 0):.0f} s; checkpoint {tc.run_dir}/last.pt"
        )

    if argv is not None:
        sys.argv = [sys.argv[0], *argv]
    _run()
    return status["code"]
