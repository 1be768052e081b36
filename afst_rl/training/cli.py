"""afst-train: the Hydra front end of :func:`afst_rl.training.train.train`.

``afst-train resume=RUN/last.pt [overrides]`` continues a run: the settings are the run's own
(the checkpoint's stored config), the folder is the run's own (the checkpoint's), and only the
overrides given on the command line change anything; they are printed. An override that would
change the architecture, the method or the action pipeline is refused
(:data:`afst_rl.training.run.FIXED_ON_RESUME`). ``hydra.run.dir=NEW`` continues the run in
another folder instead.

``resume=auto`` continues the run in the job's own folder (Hydra's output dir) when it holds a
last.pt, exactly as ``resume=<that last.pt>`` would (the run's saved settings, the command-line
overrides applied, checked and printed), and starts a fresh run there when it holds none. A run
with nothing left to train (its decisions reached ``total_frames``, or its ``patience`` ran out)
says so and returns at once. So a killed sweep, ``afst-train -m +experiment=reproduce ...``
(which sets resume=auto), continues where it stopped when the same command is run again:
finished jobs are skipped, the interrupted one resumes from its last.pt, the others start.

Ctrl-C prints one line instead of a traceback, naming the epoch it stopped, the epoch the run's
last.pt holds and the command that continues the run, and exits with status 130.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
AUTO = "auto"  # resume=auto: continue the job folder's last.pt if there is one, else start


def auto_resume(resume: str | None, run_dir: str | None) -> str | None:
    """The checkpoint a run continues from: ``resume`` itself, or for ``resume=auto``
    ``run_dir/last.pt`` when it exists and None (a fresh run) when it does not."""
    if resume != AUTO:
        return resume
    if run_dir is None:
        raise ValueError("resume=auto needs the run's folder (run_dir / hydra.run.dir)")
    last = Path(run_dir) / "last.pt"
    return str(last) if last.exists() else None


def _parsed(override: str):
    """Hydra's own reading of one command-line override (its key, value and kind)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    return OverridesParser.create().parse_override(override)


def _override_name(override: str) -> str:
    """ "+a.b=1", "++a.b=1", "~a.b" -> "a.b" (the dotted key a command-line override sets)."""
    return _parsed(override).key_or_group


def _override_value(args: Sequence[str], key: str) -> str | None:
    """The value that the last override of ``key`` in ``args`` gives it, as Hydra reads it
    (quotes removed; "null" -> None), or None when none sets it. Flags (``-m``) are skipped."""
    value = None
    for arg in args:
        if arg.startswith("-") or "=" not in arg:
            continue
        override = _parsed(arg)
        if override.key_or_group == key and not override.is_delete():
            raw = override.value()
            value = None if raw is None else str(raw)
    return value


def _override_keys(overrides: Sequence[str]) -> set[str]:
    """Top-level keys that command-line overrides set ("+a.b=1" -> "a"); Hydra's own skipped."""
    names = {_override_name(o).split(".", 1)[0] for o in overrides}
    return names - {"hydra"}


def _file_settings(path: Path) -> set[str]:
    """The dotted keys a config group option's file sets; an option without "@package
    _global_" sets keys below its group (network=mid sets network.channels, ...)."""
    from omegaconf import OmegaConf

    from afst_rl.training.run import flat_settings

    content = flat_settings(OmegaConf.to_container(OmegaConf.load(path)) or {})
    prefix = "" if "@package _global_" in path.read_text() else f"{path.parent.name}."
    return {prefix + name for name in content}


def _option_settings(path: Path) -> set[str]:
    """The settings a config group option decides: the keys its file sets, or for an option
    that sets none (preset=cpu: the dataclass defaults) the keys its sibling options set."""
    own = _file_settings(path)
    if own:
        return own
    siblings = (p for p in sorted(path.parent.glob("*.yaml")) if p != path)
    return set().union(*map(_file_settings, siblings))


def explicit_settings(
    cfg, overrides: Sequence[str], choices: Mapping[str, str | None]
) -> dict[str, object]:
    """{dotted name: value in the resolved ``cfg``} of every setting the command line sets:
    each ``key=value`` override, and each key that the chosen option of an overridden config
    group sets (``method=camdrl`` sets method, action.kind, estimator, gamma, ...; the empty
    ``preset=cpu`` sets what ``preset=paper`` sets, to the defaults; ``preset=`` or
    ``collector=`` also brings the matching ``preset_collector`` option).
    ``resume`` and Hydra's own settings are left out."""
    from omegaconf import OmegaConf

    from afst_rl.training.run import flat_settings

    names, groups = set(), set()
    for override in overrides:
        name = _override_name(override)
        if name.split(".", 1)[0] in ("hydra", "resume"):
            continue
        (groups if (CONF_DIR / name).is_dir() else names).add(name)
    if groups & {"preset", "collector"}:
        groups.add("preset_collector")
    for group in groups:
        option = choices.get(group)
        path = CONF_DIR / group / f"{option}.yaml"
        if option and path.is_file():
            names |= _option_settings(path)
    # not training settings: Hydra's own and a defaults list (of an +experiment= bundle), and
    # resume, which the caller resolves
    names = {n for n in names if n.split(".", 1)[0] not in ("hydra", "defaults", "resume")}
    values = {}
    for name in names:
        value = OmegaConf.select(cfg, name)
        if OmegaConf.is_config(value):
            value = OmegaConf.to_container(value, resolve=True)
        values.update(flat_settings({name: value}) if isinstance(value, dict) else {name: value})
    return dict(sorted(values.items()))


class Resumed(NamedTuple):
    """A resumed run: its config, the saved config it continues, the checkpoint's counters and
    the flat changes applied."""

    config: object
    saved: dict
    counters: dict
    changes: dict


def resumed_config(
    resume: str, changes: dict, run_dir: str, overrides: Sequence[str] | None = None
) -> Resumed:
    """The config of the run that ``resume`` belongs to, continued in ``run_dir`` with the flat
    ``changes`` applied (:func:`afst_rl.training.run.resume_settings`).

    With the command line's ``overrides``, a change that only a config group brought and the
    run's trainer does not have (``+experiment=reproduce`` sets policy_iters, which an SDDQN run
    lacks) is dropped, as on a fresh start; a ``key=value`` override of such a key stays an error.
    """
    import json

    from afst_rl.training.run import load_resumable, resume_settings
    from afst_rl.training.train import config_class

    path = Path(resume)
    ckpt = load_resumable(path)
    saved = ckpt.get("config")
    if saved is None and (path.parent / "config.json").is_file():
        saved = json.loads((path.parent / "config.json").read_text())
    if saved is None:
        raise ValueError(f"'{path}' stores no config and has no config.json beside it")
    config_cls = config_class(saved.get("algorithm", "ppo"))
    if overrides is not None:
        keep = set(config_cls.__dataclass_fields__) | _override_keys(overrides)
        changes = {k: v for k, v in changes.items() if k.split(".", 1)[0] in keep}
    foreign = sorted({k.split(".", 1)[0] for k in changes} - set(config_cls.__dataclass_fields__))
    if foreign:
        raise ValueError(
            f"setting(s) {foreign} do not apply to the resumed run (algorithm="
            f"{saved.get('algorithm', 'ppo')!r}, {config_cls.__name__})"
        )
    merged = resume_settings(saved, changes)
    merged.update(resume=str(path), run_dir=run_dir)
    return Resumed(config_cls.from_dict(merged), saved, ckpt.get("counters", {}), changes)


def resume_report(resume: str, run_dir: str, saved: dict, changes: dict, counters: dict) -> str:
    """What a resume does, for the console: where, from which counters, and each change."""
    from afst_rl.training.run import flat_settings

    old = flat_settings(saved)
    head = (
        f"afst-train: resuming {resume} (epoch {counters.get('epoch')}, {counters.get('frames')} "
        f"decisions) in {run_dir}"
    )
    if not changes:
        return head + " with the run's own settings (no overrides)"
    lines = [
        f"  {k}: {old.get(k)!r} -> {v!r}" + ("" if old.get(k) != v else " (unchanged)")
        for k, v in changes.items()
    ]
    return head + "; command-line overrides:\n" + "\n".join(lines)


def config_from_hydra(
    cfg,
    run_dir: str | None = None,
    overrides: Sequence[str] = (),
    choices: Mapping[str, str | None] | None = None,
):
    """Resolved Hydra config -> the plain config of its ``algorithm`` (PPOConfig or DQNConfig);
    library code never sees a DictConfig.

    conf/ composes one tree for every method (on the ConfigStore schema of every trainer's
    settings, :func:`afst_rl.training.train.register_train_config`), so it always holds the PPO
    and the SDDQN settings; the chosen trainer's config drops the other's. A key that no
    trainer knows (``+learning_rate=0.1``) is an error, and so is one of the other trainer's
    keys set on the command line (``overrides``, e.g. ``method=sddqn policy_iters=5``), which
    would otherwise be ignored.

    With ``resume`` set, the config is the resumed run's own with only the command-line
    ``overrides`` applied (:func:`resumed_config`; ``choices`` are Hydra's chosen group options);
    ``resume=auto`` is that for ``run_dir/last.pt``, or a fresh run when there is none.
    A fresh run with ``init_from`` and no network override takes the checkpoint's network
    (:func:`adopt_init_network`).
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
    d["resume"] = auto_resume(d.get("resume"), d.get("run_dir"))
    if d["resume"]:
        changes = explicit_settings(cfg, overrides, choices or {})
        return resumed_config(d["resume"], changes, d["run_dir"], overrides).config
    foreign = sorted((_override_keys(overrides) & set(d)) - set(config_cls.__dataclass_fields__))
    if foreign:
        raise ValueError(
            f"setting(s) {foreign} do not apply to algorithm={d.get('algorithm', 'ppo')!r} "
            f"({config_cls.__name__}); drop them or pick the method that uses them"
        )
    if d.get("init_from") and "network" not in _override_keys(overrides):
        adopt_init_network(d)
    return config_cls.from_dict(d)


def adopt_init_network(d: dict) -> None:
    """``init_from=CHECKPOINT`` without a ``network``/``network.*`` override: the run takes
    the checkpoint's network settings (its weights only fit that architecture), in place in the
    config dict ``d``, and says which changed. Only a run whose network is the default one
    adopts: one that chose a network, on the command line or through a config group (an
    ``+experiment=`` bundle, ``network=mid`` composed in Python), keeps it, and a network that
    does not fit is refused by :func:`afst_rl.training.run.init_checkpoint`."""
    from dataclasses import asdict

    from afst_rl.checkpoint import load_checkpoint
    from afst_rl.modules import NetworkSpec
    from afst_rl.training.run import flat_settings

    mine = flat_settings(d["network"])
    if mine != flat_settings(asdict(NetworkSpec())):
        return  # a network was chosen
    config = load_checkpoint(d["init_from"]).get("config")
    saved = config.get("network") if isinstance(config, dict) else None
    if not isinstance(saved, dict):
        return
    changed = {k: v for k, v in flat_settings(saved).items() if k in mine and mine[k] != v}
    if changed:
        d["network"].update({k: v for k, v in saved.items() if k in d["network"]})
        print(
            f"afst-train: init_from={d['init_from']}: the checkpoint's network, "
            + ", ".join(f"network.{k}={v!r}" for k, v in changed.items()),
            flush=True,
        )


def compose_train(overrides: Sequence[str] = ()):
    """The afst-train config (a DictConfig, before :func:`config_from_hydra`) of command-line
    style ``overrides``, for scripts and tests."""
    from hydra import compose, initialize_config_dir

    from afst_rl.training.train import register_train_config

    register_train_config()
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        return compose("train", overrides=list(overrides))


def _resume_arguments(args: list[str]) -> list[str]:
    """The overrides to add for ``resume=RUN/ckpt.pt`` without ``hydra.run.dir``: run Hydra's
    job in the checkpoint's run folder (the one holding its config.json), writing no new
    .hydra/ there (none otherwise)."""
    resume = _override_value(args, "resume") or ""
    folder = Path(resume).parent
    if resume in ("", AUTO) or _override_value(args, "hydra.run.dir") is not None:
        return []
    if not (folder / "config.json").is_file():
        return []  # not a run folder: config_from_hydra says so
    return [f"hydra.run.dir='{folder}'", "hydra.output_subdir=null"]


def _own_hydra_subdir(args: list[str]) -> tuple[list[str], str | None]:
    """(args without ``hydra.output_subdir``, the subfolder Hydra would have written its
    config.yaml / hydra.yaml / overrides.yaml to: ".hydra", the command line's, or None);
    afst-train then runs Hydra with ``hydra.output_subdir=null``.

    afst-train writes those files itself once the run's checks pass, so a refused run leaves
    the folder it was refused for as it was (Hydra writes them before the task starts)."""
    given = any(
        "=" in a and not a.startswith("-") and _override_name(a) == "hydra.output_subdir"
        for a in args
    )
    subdir = _override_value(args, "hydra.output_subdir") if given else ".hydra"
    kept = [
        a
        for a in args
        if a.startswith("-") or "=" not in a or _override_name(a) != "hydra.output_subdir"
    ]
    return kept, subdir or None


def _hydra_command_line(user: list[str], extra: list[str]) -> list[str]:
    """The user's arguments with afst-train's own overrides ``extra`` placed among the user's
    overrides (before the first one, or first of all when there is none), where Hydra's parser
    reads them as overrides: appended after a flag they would be taken as its value
    (``--info``) or refused (``network=authors --cfg job``)."""
    first = next((i for i, a in enumerate(user) if "=" in a and not a.startswith("-")), 0)
    return [*user[:first], *extra, *user[first:]]


def _save_hydra_files(cfg, hydra_cfg, run_dir: str, subdir: str | None) -> None:
    """Write Hydra's three files of a job (config.yaml, hydra.yaml, overrides.yaml) into
    ``run_dir/subdir``, as Hydra itself would have (nothing when ``subdir`` is None)."""
    from omegaconf import OmegaConf, open_dict

    if subdir is None:
        return
    folder = Path(run_dir) / subdir
    folder.mkdir(parents=True, exist_ok=True)
    hydra_node = OmegaConf.create({"hydra": OmegaConf.to_container(hydra_cfg)})
    with open_dict(hydra_node):
        hydra_node.hydra.output_subdir = subdir
    (folder / "config.yaml").write_text(OmegaConf.to_yaml(cfg))
    (folder / "hydra.yaml").write_text(OmegaConf.to_yaml(hydra_node))
    (folder / "overrides.yaml").write_text(OmegaConf.to_yaml(hydra_cfg.overrides.task))


def _forget_checkpointless_start(run_dir: str) -> None:
    """resume=auto in a folder with no checkpoint: the config.json of a start that died before
    its first checkpoint holds nothing to continue, so it is removed (and said) before the fresh
    run; a folder with a checkpoint but no last.pt is refused by the fresh run's check."""
    folder = Path(run_dir)
    if (folder / "config.json").is_file() and not list(folder.glob("*.pt")):
        (folder / "config.json").unlink()
        print(
            f"afst-train: resume=auto: {folder} holds no checkpoint, only the config.json of a "
            "start that died before its first one; starting afresh",
            flush=True,
        )


def interrupted_line(run_dir: str, epoch: int | None, resume: str | None, sweep: bool) -> str:
    """afst-train's one line on Ctrl-C: the epoch it stopped (None: not in an epoch), the epoch
    ``run_dir``'s last.pt holds and how to continue (``resume``: the checkpoint the run itself
    continued; ``sweep``: a job of a multirun)."""
    from afst_rl.checkpoint import CheckpointError, load_checkpoint

    last = Path(run_dir) / "last.pt"
    head = "afst-train: interrupted" + ("" if epoch is None else f" at epoch {epoch}")
    try:
        saved = load_checkpoint(last)["counters"]["epoch"] if last.is_file() else None
    except (CheckpointError, KeyError, TypeError):
        saved = None
    if saved is not None:
        how = f"{last} holds epoch {saved}; continue with afst-train resume={last}"
    elif resume:  # continued into a new folder that has no last.pt of its own yet
        how = (
            f"no checkpoint in {run_dir} yet; continue with afst-train resume={resume} "
            f"hydra.run.dir={run_dir}"
        )
    else:
        how = (
            f"no checkpoint in {run_dir} yet, nothing to continue; start afresh there with "
            "the same command and resume=auto"
        )
    return f"{head}; {how}" + ("; or rerun the sweep with resume=auto" if sweep else "")


def _drop_own_empty_job_log(run_dir: str, since_ns: int) -> None:
    """Remove the empty job log (cli.log) Hydra opened in ``run_dir`` for a refused run, and
    its handler; only a log this command created (modified at or after ``since_ns``, when
    afst-train started), never one that was there before."""
    import logging

    root, folder = logging.getLogger(), Path(os.path.abspath(run_dir))
    for handler in list(root.handlers):
        if not isinstance(handler, logging.FileHandler):
            continue
        path = Path(handler.baseFilename)
        try:
            stat = path.stat()
        except OSError:
            continue
        if path.parent == folder and stat.st_size == 0 and stat.st_mtime_ns >= since_ns:
            handler.close()
            root.removeHandler(handler)
            path.unlink(missing_ok=True)


def main(argv: list[str] | None = None) -> int:
    import hydra
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode
    from omegaconf import DictConfig

    from afst_rl.checkpoint import CheckpointError
    from afst_rl.training.run import (
        check_fresh_run_dir,
        check_scenario,
        init_checkpoint,
        stop_reason,
    )
    from afst_rl.training.train import register_train_config, train

    started = time.time_ns()  # a job log modified since then is this command's own
    register_train_config()  # conf/train.yaml composes on it
    if not CONF_DIR.is_dir():
        print(
            f"error: config folder {CONF_DIR} not found (install the project with pip install -e .)",
            file=sys.stderr,
        )
        return 2
    status = {"code": 0}
    user = list(sys.argv[1:] if argv is None else argv)
    ours = _resume_arguments(user)  # hydra.run.dir of a resumed run's own folder, or nothing
    user, subdir = _own_hydra_subdir(user)
    args = _hydra_command_line(user, [*ours, "hydra.output_subdir=null"])
    run_dir_given = _override_value(argv or sys.argv[1:], "hydra.run.dir") is not None

    @hydra.main(config_path=str(CONF_DIR), config_name="train", version_base="1.3")
    def _run(cfg: DictConfig) -> None:
        hydra_cfg = HydraConfig.get()
        run_dir, task = hydra_cfg.runtime.output_dir, hydra_cfg.overrides.task
        try:
            resume = auto_resume(cfg.get("resume"), run_dir)
            if not resume:
                if cfg.get("resume") == AUTO:
                    print(
                        f"afst-train: resume=auto: no last.pt in {run_dir}, a fresh run", flush=True
                    )
                    _forget_checkpointless_start(run_dir)
                tc = config_from_hydra(cfg, run_dir, task)
                check_fresh_run_dir(run_dir)  # before anything is written there
                check_scenario(tc)  # a bad map or tasks file, too
                if tc.init_from:
                    init_checkpoint(tc)
                _save_hydra_files(cfg, hydra_cfg, run_dir, subdir)
            else:
                started_from = cfg.get("init_from") and "init_from" in _override_keys(task)
                if started_from and cfg.resume != AUTO:
                    raise ValueError(
                        "resume= continues a run and init_from= starts a new one from a "
                        "checkpoint's weights; give one of them"
                    )
                if not Path(resume).is_file():
                    raise ValueError(
                        f"resume={resume}: checkpoint not found (looked for "
                        f"{Path(resume).resolve()}); resume from a run's last.pt"
                    )
                in_run_folder = (Path(resume).parent / "config.json").is_file()
                if cfg.resume != AUTO and not run_dir_given and not in_run_folder:
                    raise ValueError(
                        f"'{resume}' is not in a run folder (no config.json beside it); "
                        "name the folder the continued run writes to: hydra.run.dir=runs/..."
                    )
                changes = explicit_settings(cfg, task, hydra_cfg.runtime.choices)
                tc, saved, counters, changes = resumed_config(resume, changes, run_dir, task)
                if started_from:  # resume=auto: a rerun of a fork's command continues it
                    if saved.get("init_from") != cfg.init_from:
                        raise ValueError(
                            f"resume=auto: the run in {run_dir} started from "
                            f"init_from={saved.get('init_from')}, not {cfg.init_from}; give "
                            "another hydra.run.dir for a new run"
                        )
                    print(
                        f"afst-train: resume=auto: continuing {resume}, which started from "
                        f"init_from={cfg.init_from} (not loaded again)",
                        flush=True,
                    )
                if not (Path(run_dir) / str(subdir or ".hydra")).exists():
                    _save_hydra_files(cfg, hydra_cfg, run_dir, subdir)  # a fork's new folder
                done = stop_reason(tc, counters)
                if done is None or cfg.resume != AUTO:  # a sweep's finished job: one line
                    print(resume_report(tc.resume, run_dir, saved, changes, counters), flush=True)
                if done is not None:
                    print(
                        f"afst-train: {resume} is finished ({done}); nothing to train "
                        "(raise total_frames or patience to train on)",
                        flush=True,
                    )
                    return
        except (ValueError, TypeError) as err:
            print(f"error: bad training config: {err}", file=sys.stderr)
            status["code"] = 2
            _drop_own_empty_job_log(run_dir, started)
            return
        except CheckpointError as err:
            print(f"error: {err}", file=sys.stderr)
            status["code"] = 2
            _drop_own_empty_job_log(run_dir, started)
            return
        try:
            result = train(tc)
        except (CheckpointError, ValueError, OSError) as err:
            print(f"error: {err}", file=sys.stderr)
            status["code"] = 2
            _drop_own_empty_job_log(run_dir, started)
            return
        except KeyboardInterrupt as err:  # Ctrl-C: one line, then the sweep (if any) stops too
            sweep = hydra_cfg.mode == RunMode.MULTIRUN
            line = interrupted_line(run_dir, getattr(err, "epoch", None), tc.resume, sweep)
            print(line, file=sys.stderr, flush=True)
            status["interrupted"] = True
            raise
        print(
            f"done: {result.get('epoch')} epochs, {result.get('frames')} decisions, {result.get('wall_time', 0):.0f} s; checkpoint {tc.run_dir}/last.pt"
        )

    sys.argv = [sys.argv[0], *args]
    try:
        _run()
    except KeyboardInterrupt:
        if not status.get("interrupted"):  # outside the training itself
            print("afst-train: interrupted", file=sys.stderr, flush=True)
        return 130
    return status["code"]
