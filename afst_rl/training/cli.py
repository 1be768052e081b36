"""afst-train: the Hydra front end of :func:`afst_rl.training.ppo.train`."""

from __future__ import annotations

import sys
from pathlib import Path

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"


def config_from_hydra(cfg, run_dir: str | None = None):
    """Resolved Hydra config -> plain TrainConfig (library code never sees a DictConfig)."""
    from omegaconf import OmegaConf

    from afst_rl.training.ppo import TrainConfig

    d = OmegaConf.to_container(cfg, resolve=True)
    d.pop("hydra", None)
    if run_dir is not None:
        d["run_dir"] = run_dir
    unknown = sorted(set(d) - set(TrainConfig.__dataclass_fields__))
    if unknown:
        raise ValueError(
            f"unknown training setting(s) {unknown}; see conf/train.yaml for the valid keys"
        )
    return TrainConfig.from_dict(d)


def main(argv: list[str] | None = None) -> int:
    import hydra
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import DictConfig

    from afst_rl.training.ppo import train

    if not CONF_DIR.is_dir():
        print(
            f"error: config folder {CONF_DIR} not found (install the project with pip install -e .)",
            file=sys.stderr,
        )
        return 2
    status = {"code": 0}

    @hydra.main(config_path=str(CONF_DIR), config_name="train", version_base="1.3")
    def _run(cfg: DictConfig) -> None:
        try:
            tc = config_from_hydra(cfg, HydraConfig.get().runtime.output_dir)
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
