"""What every trainer shares: the settings of a run, its folder and config.json, the record in
its checkpoints, the progress bar, and the bookkeeping after each epoch (validation, best.pt,
logging, periodic last.pt, the stops: early stopping on validation SR and the wall-time limit).

Each trainer's config (:class:`~afst_rl.training.ppo.PPOConfig`,
:class:`~afst_rl.training.dqn.DQNConfig`) extends :class:`TrainConfig` with its own settings.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

from tqdm import tqdm

from afst_rl import wait_policy
from afst_rl.bounds import (
    BOOL,
    NON_NEGATIVE_INT,
    POSITIVE,
    POSITIVE_INT,
    check_bounds,
    number,
    one_of,
    optional,
    setting,
)
from afst_rl.checkpoint import (
    CheckpointError,
    load_checkpoint,
    remove_stray_temporaries,
    write_text_atomic,
)
from afst_rl.cpu import configure_threads
from afst_rl.envs.navigation import MODES
from afst_rl.episodes import TEST_SEED, VALIDATION_SEED, EvalSummary, run_episodes
from afst_rl.modules import NetworkSpec
from afst_rl.modules.precision import PRECISIONS, resolve_precision
from afst_rl.training.factory import COLLECTORS, ActionConfig, make_env, scenario_kwargs
from afst_rl.training.logging import LOGGERS, rewind_logs
from afst_rl.training.seeding import seed_everything
from afst_rl.world import SCENARIOS
from afst_rl.world.grid_map import ros_map_image


@dataclass
class TrainConfig:
    """Settings every trainer shares (units in comments). See conf/ for the presets.

    Each setting declares its bound next to its default (:mod:`afst_rl.bounds`; every numeric
    field of every trainer's config, ``action`` and ``network`` has one: tests/test_resume.py);
    the bounds and the relations between settings are checked when a config is built
    (:func:`check_settings`), before anything is written. These defaults are afst-train's too: conf/train.yaml composes
    on them (:func:`afst_rl.training.train.register_train_config`).
    """

    method: str = "afst"
    ablation: str = "none"
    algorithm: str = "ppo"  # ppo | dqn (SDDQN)
    seed: int = setting(0, NON_NEGATIVE_INT)
    run_dir: str = "runs/afst"
    # environment
    scenario: str = setting("sparse", one_of(lambda: SCENARIOS))
    map: str | None = None  # scenario=from_map: ROS map YAML or gray image to train on
    # [m/px] of a gray-image map (a YAML states its own)
    map_resolution: float = setting(0.05, POSITIVE)
    tasks: str | None = None  # scenario=from_map: CSV of start/goal rows (None: random pairs)
    # training envs of the drawn scenarios: consecutive episodes sharing one obstacle layout
    # (validation and evaluation keep the scenario's own 8, so their episodes stay fixed)
    episodes_per_layout: int = setting(8, POSITIVE_INT)
    mode: str = setting("mode1", one_of(MODES))
    num_envs: int = setting(128, POSITIVE_INT)  # robots per worker
    workers: int = setting(1, POSITIVE_INT)  # collector processes (1 = in-process)
    collector: str = setting("sync", one_of(COLLECTORS))  # sync | multisync | ray
    ray_address: str | None = None  # collector=ray: None = local cluster, "auto", "host:port"
    action: ActionConfig = field(default_factory=ActionConfig)
    # returns
    gamma: float = setting(0.975, number(0, 1))  # per second for SMDP targets, per decision for gae
    # rewards are multiplied by this for learning only
    reward_scale: float = setting(0.01, POSITIVE)
    # budget and updates
    # A "frame" is torchrl's collector step, here one SMDP decision (v, omega, d) of one robot,
    # however long its d: the names are torchrl's (SyncDataCollector(frames_per_batch=,
    # total_frames=)) and the checkpoints' counters["frames"] and the logs' step keep them.
    frames_per_batch: int = setting(4096, POSITIVE_INT)  # decisions per epoch
    # the cpu preset's budget (conf/preset/cpu.yaml sets nothing: it is these defaults)
    total_frames: int = setting(6_000_000, POSITIVE_INT)  # decisions in all
    # [s] stop (and checkpoint) after this much training
    max_wall_time: float | None = setting(4800.0, optional(POSITIVE))
    # clip each update's gradient to this norm (null / None: no clipping, Spinning Up's PPO)
    max_grad_norm: float | None = setting(1.0, optional(POSITIVE))
    # network
    network: NetworkSpec = field(default_factory=NetworkSpec)
    # evaluation, logging, checkpoints
    eval_every: int = setting(10, POSITIVE_INT)  # epochs
    eval_episodes: int = setting(100, POSITIVE_INT)
    eval_seed: int = setting(VALIDATION_SEED, NON_NEGATIVE_INT)
    # stop after this many validations without a new best SR (0 = off)
    patience: int = setting(0, NON_NEGATIVE_INT)
    checkpoint_every: int = setting(5, POSITIVE_INT)  # epochs
    # keep a weights-only snapshot, snapshots/epoch_<E>.pt, every this many epochs (0 = off):
    # checkpoints of one run differ a lot off the training scenario, so compare several
    snapshot_every: int = setting(0, NON_NEGATIVE_INT)  # epochs
    logger: str = setting("csv", one_of(LOGGERS))  # csv | tensorboard
    resume: str | None = None
    # a checkpoint whose weights a fresh run starts from (fine-tuning): same method, network
    # and action pipeline; counters, optimisers and logs start anew (resume= continues instead)
    init_from: str | None = None
    # torch threads per process (0 = cores // concurrent processes)
    threads: int = setting(0, NON_NEGATIVE_INT)
    progress: bool = setting(True, BOOL)
    # fp32 | bf16: the networks' layers in bf16 autocast, float32 weights, optimisers and losses
    # (afst_rl.modules.precision); a bf16 run on a CPU without bf16 kernels runs (and records) fp32
    precision: str = setting("fp32", one_of(PRECISIONS))

    def __post_init__(self) -> None:
        if isinstance(self.action, dict):
            self.action = ActionConfig(**self.action)
        if isinstance(self.network, dict):
            self.network = NetworkSpec.from_dict(self.network)
        check_settings(self)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["network"] = self.network.to_dict()
        return d

    @classmethod
    def from_dict(cls, d: dict):
        """The config of ``d``'s entries that this class knows (others, e.g. the other trainer's
        settings in a stored config.json, are ignored)."""
        known = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in known})


def check_settings(cfg) -> None:
    """Raise ValueError naming the first setting of ``cfg`` that breaks its declared bound
    (:func:`afst_rl.bounds.check_bounds`, e.g. "policy_lr must be a number > 0, got -0.001"),
    then the first relation between settings that does not hold."""
    check_bounds(cfg)
    if not cfg.action.min_duration < cfg.action.max_duration:
        raise ValueError(
            f"action.min_duration ({cfg.action.min_duration}) must be < action.max_duration "
            f"({cfg.action.max_duration})"
        )
    init_loc = getattr(cfg, "init_loc", None)
    if init_loc is not None and len(init_loc) != cfg.action.dim:
        raise ValueError(
            f"init_loc must have {cfg.action.dim} entries (the policy action of "
            f"action.kind={cfg.action.kind!r}), got {list(init_loc)}"
        )
    net = cfg.network
    if net.kernels is not None and len(net.kernels) != len(net.channels):
        raise ValueError(
            f"network.kernels must have one size per conv layer (network.channels has "
            f"{len(net.channels)}), got {list(net.kernels)}; or null for 5, then 3s"
        )
    if net.cnn_output_size() < 1:
        raise ValueError(
            f"network.channels / kernels / stride / pool shrink the {net.map_size}-cell local map "
            f"to nothing ({len(net.channels)} layers of stride {net.stride}, pool {net.pool}); "
            "use fewer layers, stride 1 or no pooling"
        )
    if cfg.scenario == "from_map" and not cfg.map:
        raise ValueError(
            "scenario=from_map needs map=path/to/map.yaml (a ROS map_server YAML) or a gray image"
        )
    if cfg.scenario != "from_map" and (cfg.map or cfg.tasks):
        raise ValueError(
            f"map= and tasks= are read by scenario=from_map only, not scenario={cfg.scenario}"
        )
    if cfg.frames_per_batch % (cfg.num_envs * cfg.workers):
        raise ValueError(
            f"frames_per_batch ({cfg.frames_per_batch}) must be a multiple of num_envs * workers "
            f"({cfg.num_envs} * {cfg.workers})"
        )
    check_training_streams(cfg)


def training_stream(seed: int, worker: int) -> int:
    """The episode stream (seed) the training envs of collector worker ``worker`` draw from."""
    return 1000 * seed + worker


def training_workers(cfg) -> int:
    """How many collector workers draw training episodes, each from its own stream: ``workers``
    when collection runs in worker processes, else 1 (worker 0, in-process), as
    :func:`~afst_rl.training.collect.make_collector` builds them."""
    return cfg.workers if wait_policy.spawns_workers(cfg.collector, cfg.workers) else 1


def _collisions(seed: int, workers: int, streams) -> list[tuple[int, int]]:
    """(worker, stream) of each of ``streams`` that a worker of ``seed`` would draw from."""
    hits = [(stream - training_stream(seed, 0), stream) for stream in streams]
    return sorted((w, stream) for w, stream in hits if 0 <= w < workers)


def check_training_streams(cfg) -> None:
    """A ValueError naming ``seed`` when a training env of ``cfg`` would draw the episodes of an
    evaluation stream: 1000 * seed + worker = 10000 (validation), 100000 (test) or eval_seed."""
    evaluation = {
        TEST_SEED: f"test stream {TEST_SEED} (afst-eval's seed)",
        VALIDATION_SEED: f"validation stream {VALIDATION_SEED} (eval_seed's default)",
        cfg.eval_seed: f"validation stream of this run (eval_seed={cfg.eval_seed})",
    }
    workers = training_workers(cfg)
    hits = _collisions(cfg.seed, workers, evaluation)
    if not hits:
        return
    worker, stream = hits[0]
    free = cfg.seed + 1
    while _collisions(free, workers, evaluation):
        free += 1
    who = f"its worker {worker} (of workers={workers})" if workers > 1 else "it"
    raise ValueError(
        f"seed={cfg.seed} would train on the {evaluation[stream]}: {who} draws training "
        f"episodes from stream 1000 * seed + worker = {stream}; pick another seed "
        f"(e.g. seed={free})"
    )


# What a checkpoint's weights mean: a run that starts from them (init_from=) must share these.
WEIGHTS_MEANING = ("algorithm", "method", "action", "network")


def init_checkpoint(cfg: TrainConfig) -> dict:
    """Load ``cfg.init_from``, the checkpoint whose weights a fresh run starts from; a
    CheckpointError when it was trained with another algorithm, method, action pipeline or
    network than ``cfg`` (its weights would mean something else)."""
    ckpt = load_checkpoint(cfg.init_from)
    old = flat_settings(ckpt.get("config") or {})
    mine = flat_settings({k: v for k, v in cfg.to_dict().items() if k in WEIGHTS_MEANING})
    diffs = [
        f"{name}: {old[name]!r} in the checkpoint, {value!r} here"
        for name, value in mine.items()
        if name in old and old[name] != value
    ]
    if diffs:
        raise CheckpointError(
            f"init_from={cfg.init_from}: its weights were trained with other settings; start "
            "from a checkpoint of the same method, network and action pipeline, or set these "
            "to the checkpoint's: " + "; ".join(diffs)
        )
    return ckpt


def check_scenario(cfg: TrainConfig) -> None:
    """Build the run's scenario once (loading its map and tasks) so that a bad map, tasks file
    or a start inside an obstacle is refused before anything is written (MapError / ValueError)."""
    from afst_rl.world import make_scenario

    make_scenario(cfg.scenario, **scenario_kwargs(cfg))


def start_run(cfg: TrainConfig) -> Path:
    """Seed, set threads, create the run directory and save the resolved config.json in it."""
    seed_everything(cfg.seed)
    # The learner and any collector workers take turns (synchronous collection), so each may
    # use every core; an explicit threads= applies to all of them.
    configure_threads(cfg.threads, who="afst-train")
    cfg.precision = resolve_precision(cfg.precision, who="afst-train")
    if cfg.precision == "bf16":
        print(
            "afst-train: precision bf16 (network layers in bf16 autocast; float32 weights, "
            "optimisers, log-probabilities and losses)",
            file=sys.stderr,
            flush=True,
        )
    if wait_policy.spins() and wait_policy.spawns_workers(cfg.collector, cfg.workers):
        print(
            "afst-train: warning: OpenMP threads spin, so the learner's idle threads take cores "
            f"from its {cfg.workers} collector workers; run with OMP_WAIT_POLICY=PASSIVE (a "
            "collector chosen in a config file or a resumed run's config is not seen at import)",
            file=sys.stderr,
            flush=True,
        )
    check_scenario(cfg)
    if cfg.init_from and not cfg.resume:
        init_checkpoint(cfg)  # refused before anything is written
    resolve_sources(cfg)
    run_dir = Path(cfg.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    strays = remove_stray_temporaries(run_dir) + remove_stray_temporaries(run_dir / SNAPSHOTS)
    for stray in strays:
        print(f"afst-train: removed {stray}, left by a save that was interrupted", flush=True)
    if not cfg.resume:
        check_fresh_run_dir(run_dir)
    if not cfg.resume and (run_dir / "logs").is_dir():
        # the scalars of an earlier start here that died before its first last.pt (a sweep
        # rerun with resume=auto starts such a job afresh): the CSV logger would append to them
        rewind_logs(run_dir, 0)
    write_text_atomic(run_dir / "config.json", json.dumps(run_record(cfg)["config"], indent=2))
    return run_dir


# The files of a scenario=from_map run, by setting: config.json and the checkpoints record each
# one's content hash (:func:`source_key`), and a resume refuses a file of other content
# (check_sources): a relative map= resumed from another folder would train on another map.
SOURCES = ("map", "tasks")


def source_key(name: str) -> str:
    """The run record's key of the content hash of setting ``name`` ("map" -> "map_sha256")."""
    return f"{name}_sha256"


def resolve_sources(cfg: TrainConfig) -> None:
    """Make ``cfg.map`` and ``cfg.tasks`` absolute (as the run's folder is): config.json and the
    checkpoints then name the files the run read, whatever folder it is resumed from."""
    for name in SOURCES:
        value = getattr(cfg, name)
        if value:
            setattr(cfg, name, str(Path(value).resolve()))


def _map_files(path: Path) -> list[Path]:
    """The files a map reads: a ROS YAML and the image it names; a gray image alone."""
    if path.suffix not in (".yaml", ".yml"):
        return [path]
    import yaml

    try:
        image = ros_map_image(path, yaml.safe_load(path.read_text())["image"])
    except (OSError, yaml.YAMLError, TypeError, KeyError):
        return [path]  # the map's loading says what is wrong with it
    return [path, image]


def source_sha256(name: str, value: str | None) -> str | None:
    """The sha256 of the content of setting ``name``'s file ``value`` (a ROS map: of its YAML's
    hash and its image's); None when there is none or it does not read."""
    if not value:
        return None
    files = _map_files(Path(value)) if name == "map" else [Path(value)]
    try:
        hashes = [hashlib.sha256(f.read_bytes()).hexdigest() for f in files]
    except OSError:
        return None
    if len(hashes) == 1:
        return hashes[0]
    return hashlib.sha256("".join(hashes).encode()).hexdigest()


def source_hashes(cfg: TrainConfig) -> dict:
    """{"map_sha256": ..., "tasks_sha256": ...} of a scenario=from_map run's files (those it
    names); nothing for the other scenarios."""
    if cfg.scenario != "from_map":
        return {}
    hashes = {source_key(n): source_sha256(n, getattr(cfg, n)) for n in SOURCES}
    return {k: v for k, v in hashes.items() if v is not None}


def check_sources(cfg: TrainConfig, saved: dict, resume: str | Path) -> None:
    """A CheckpointError when the map or tasks file that the resumed ``cfg`` names holds other
    content than the one the run in ``saved`` (its stored config) trained on. A config of an
    older run, without the hashes, is not checked."""
    if cfg.scenario != "from_map":
        return
    for name in SOURCES:
        old, value = saved.get(source_key(name)), getattr(cfg, name)
        if not old or not value:
            continue
        new = source_sha256(name, value)
        if new is None or new == old:  # a missing file: the map's loading says so
            continue
        what = "map" if name == "map" else "tasks file"
        raise CheckpointError(
            f"cannot resume '{resume}': the run began on another {what}: it trained on "
            f"{name}={saved.get(name)} (sha256 {old[:12]}), but {name}={value} (here "
            f"{Path(value).resolve()}, sha256 {new[:12]}) holds other content; give {name}= "
            f"the original file to continue the run, or start a new run on this {what} from its "
            f"weights with init_from={resume}"
        )


def run_files(run_dir: str | Path) -> list[str]:
    """The files of a run in ``run_dir`` that a fresh run would overwrite: its checkpoints
    (``*.pt``) and its ``config.json``, by name."""
    run_dir = Path(run_dir)
    found = sorted(p.name for p in run_dir.glob("*.pt"))
    return found + (["config.json"] if (run_dir / "config.json").is_file() else [])


def check_fresh_run_dir(run_dir: str | Path) -> None:
    """A CheckpointError when ``run_dir`` holds a run (:func:`run_files`): a fresh run there
    would overwrite it. It names the files and how to continue the run or start elsewhere."""
    found = run_files(run_dir)
    if not found:
        return
    run_dir = Path(run_dir)
    last = run_dir / "last.pt"
    how = (
        f"continue it with resume={last}"
        if last.is_file()
        else "resume from one of its checkpoints with resume=<path>"
        if any(name.endswith(".pt") for name in found)
        else "delete its config.json if that start is of no use"
    )
    raise CheckpointError(
        f"{run_dir} already holds a run ({', '.join(found)}): {how}, or start the new run in "
        "another folder (hydra.run.dir=... / run_dir=...)"
    )


def run_record(cfg: TrainConfig) -> dict:
    """Checkpoint entries that describe the run: architecture (checked on load) and config."""
    arch = {"method": cfg.method, "action_dim": cfg.action.dim, "network": cfg.network.to_dict()}
    return {"arch": arch, "config": {**cfg.to_dict(), **source_hashes(cfg)}}


# Settings a resumed run keeps, by what they fix: the networks' shapes, the method, the action
# pipeline (what the checkpoint's weights mean), or the policy at initialisation. Every other
# setting may be changed on resume (e.g. num_envs, total_frames, policy_lr).
FIXED_ON_RESUME = {
    "network": "the architecture",
    "method": "the method",
    "algorithm": "the method",
    "ablation": "the method",
    "estimator": "the method",
    "action": "the action pipeline",
    "mode": "the action pipeline",
    "init_loc": "the initial policy",
    "init_log_std": "the initial policy",
}


def flat_settings(d: dict, prefix: str = "") -> dict:
    """{"network": {"hidden": 16}} -> {"network.hidden": 16} (lists as lists, JSON-normalised)."""
    out = {}
    for k, v in json.loads(json.dumps(d)).items():
        if isinstance(v, dict):
            out.update(flat_settings(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def fixed_differences(saved: dict, settings: dict) -> list[str]:
    """'name: X in the checkpoint, Y here (the architecture)' for each setting of
    :data:`FIXED_ON_RESUME` in the flat ``settings`` that differs from the saved config."""
    old = flat_settings(saved)
    out = []
    for name, value in flat_settings(settings).items():
        what = FIXED_ON_RESUME.get(name.split(".", 1)[0])
        if what and name in old and old[name] != value:
            out.append(f"{name}: {old[name]!r} in the checkpoint, {value!r} here ({what} differs)")
    return out


def resume_settings(saved: dict, changes: dict) -> dict:
    """The saved config dict of a run with the flat ``changes`` ({"num_envs": 32, ...}) applied.

    Raises ValueError when a change would alter a setting of :data:`FIXED_ON_RESUME`.
    """
    refused = fixed_differences(saved, changes)
    if refused:
        raise ValueError(
            "a resumed run keeps its architecture, method and action pipeline; drop these "
            "overrides or start a new run: " + "; ".join(refused)
        )
    merged = json.loads(json.dumps(saved))
    for name, value in changes.items():
        *parents, leaf = name.split(".")
        node = merged
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return merged


def _readable_checkpoints(folder: Path, skip: Path) -> list[str]:
    """'path (epoch E, F decisions)' of each other checkpoint in ``folder`` that loads."""
    good = []
    for path in sorted(folder.glob("*.pt")):
        if path.resolve() == skip.resolve():
            continue
        try:
            ckpt = load_checkpoint(path)
        except CheckpointError:
            continue
        if ckpt.get("weights_only"):  # a resume refuses it
            continue
        counters = ckpt.get("counters", {})
        good.append(f"{path} (epoch {counters.get('epoch')}, {counters.get('frames')} decisions)")
    return good


def load_resumable(path: str | Path) -> dict:
    """Load the checkpoint a run resumes from. One that does not read is a CheckpointError that
    lists the checkpoints of the same run that do (training never falls back to one by itself)."""
    path = Path(path)
    try:
        ckpt = load_checkpoint(path)
    except CheckpointError as err:
        if not path.is_file():
            raise
        good = _readable_checkpoints(path.parent, path)
        hint = (
            "checkpoints of this run that do read: "
            + "; ".join(good)
            + ". Resume from one of them with resume=<path>; the epochs after it are trained again"
            if good
            else "no other checkpoint in its folder reads; start a new run"
        )
        raise CheckpointError(f"cannot resume: {err}. {hint}") from err
    if ckpt.get("weights_only"):
        raise CheckpointError(
            f"cannot resume '{path}': it holds the weights only, without the optimisers' states "
            f"(a snapshot or a shipped copy); start a new run from its weights with init_from={path}, "
            "or resume from the run's own last.pt"
        )
    return ckpt


def resume_checkpoint(cfg: TrainConfig) -> dict:
    """Load ``cfg.resume`` (:func:`load_resumable`) for continuing ``cfg``: a CheckpointError
    when it was trained with another method, architecture or action pipeline than ``cfg`` (a
    "camdrl" run made of AFST weights is not a camdrl run)."""
    path = Path(cfg.resume)
    ckpt = load_resumable(path)
    saved = ckpt.get("config") or {"method": ckpt["arch"].get("method")}
    check_sources(cfg, saved, path)
    differences = fixed_differences(saved, cfg.to_dict())
    arch = run_record(cfg)["arch"]
    if not differences and ckpt["arch"].get("action_dim", arch["action_dim"]) != arch["action_dim"]:
        differences = [
            f"action_dim: {ckpt['arch']['action_dim']} in the checkpoint, {arch['action_dim']} here"
        ]
    if differences:
        raise CheckpointError(
            f"cannot resume '{path}' as this run: " + "; ".join(differences) + ". afst-train "
            f"resume={path} alone continues the run with its own settings"
        )
    return ckpt


def prepare_resume(cfg: TrainConfig) -> dict:
    """Check ``cfg.resume`` (:func:`resume_checkpoint`) and rewind the scalar logs in
    ``cfg.run_dir`` to its step, so the resumed run logs no step twice; returns the checkpoint."""
    ckpt = resume_checkpoint(cfg)
    rewind_logs(cfg.run_dir, int(ckpt.get("counters", {}).get("frames", 0)))
    for later in later_snapshots(cfg.run_dir, int(ckpt.get("counters", {}).get("epoch", 0))):
        later.unlink()  # trained by the run that is being rewound: this one trains them anew
        print(f"afst-train: removed {later}, a snapshot after the resumed epoch", flush=True)
    return ckpt


def later_snapshots(run_dir: str | Path, epoch: int) -> list[Path]:
    """The snapshots (``snapshot_every``) in ``run_dir`` of epochs after ``epoch``."""
    return [path for e, path in run_snapshots(run_dir) if e > epoch]


def progress_bar(cfg: TrainConfig, counters: dict) -> tqdm:
    """tqdm over decisions with ETA, resuming at the checkpoint's counter."""
    return tqdm(
        total=cfg.total_frames,
        initial=counters["frames"],
        unit="dec",
        disable=not cfg.progress,
        dynamic_ncols=True,
    )


def new_counters() -> dict:
    """The counters a fresh run starts from (saved in every checkpoint, restored on resume):
    epochs, decisions, training wall time [s], best validation SR so far (-1 = none yet) and
    validations since that best (for ``patience``)."""
    return {"epoch": 0, "frames": 0, "wall_time": 0.0, "best_success": -1.0, "evals_since_best": 0}


def stop_reason(cfg: TrainConfig, counters: dict) -> str | None:
    """Why a run at ``counters`` has nothing left to train, or None: its decision budget is
    spent, or (``patience`` > 0) its validation SR has gone ``patience`` evaluations without a
    new best."""
    if counters["frames"] >= cfg.total_frames:
        return f"{counters['frames']} decisions trained, total_frames={cfg.total_frames}"
    return patience_spent(cfg, counters)


def patience_spent(cfg: TrainConfig, counters: dict) -> str | None:
    """Why ``patience`` stops the run (its validation SR has gone ``patience`` evaluations
    without a new best), or None (patience off, or not spent)."""
    since = counters.get("evals_since_best", 0)  # absent from checkpoints older than patience
    if cfg.patience and since >= cfg.patience:
        return (
            f"validation SR has not improved on its best {counters['best_success']:.3f} in "
            f"{since} evaluations (patience={cfg.patience})"
        )
    return None


def evaluate_validation(cfg: TrainConfig, policy) -> EvalSummary:
    """Success on the fixed sparse validation set (episodes 0..E-1 of seed ``eval_seed``)."""
    env = make_env(
        cfg.scenario,
        num_envs=min(cfg.eval_episodes, 100),
        seed=cfg.eval_seed,
        mode=cfg.mode,
        action=cfg.action,
        track_return=False,
        scenario_kwargs=scenario_kwargs(cfg),
    )
    return run_episodes(env, policy, cfg.eval_episodes)


def end_epoch(
    cfg: TrainConfig,
    policy,
    counters: dict,
    metrics: dict,
    checkpoint,
    logger,
    bar,
    frames: int,
    postfix: dict,
) -> bool:
    """Book-keeping after an epoch's update, shared by the PPO and SDDQN loops: validation (and
    best.pt, and the count of validations without a new best), scalar logging, progress bar and
    JSON line, periodic last.pt. ``metrics`` gains the validation entries. Returns True (and
    prints why) when the run stops: ``patience`` validations without a new best SR, or
    ``max_wall_time`` used up."""
    if counters["epoch"] % cfg.eval_every == 0:
        summary = evaluate_validation(cfg, policy)
        metrics.update(
            val_success_rate=summary.success_rate,
            val_collision_rate=summary.collision_rate,
            val_reach_time=summary.reach_time,
        )
        if summary.success_rate > counters["best_success"]:
            counters["best_success"] = summary.success_rate
            counters["evals_since_best"] = 0
            checkpoint("best.pt", {"validation": asdict_summary(summary)})
        else:
            counters["evals_since_best"] += 1
    for k, v in metrics.items():
        if isinstance(v, (int, float)) and not (isinstance(v, float) and math.isnan(v)):
            logger.log_scalar(k, v, step=counters["frames"])
    bar.update(frames)
    bar.set_postfix(**postfix, val=f"{metrics.get('val_success_rate', float('nan')):.2f}")
    if not cfg.progress or counters["epoch"] % 10 == 0:
        line = {k: round(v, 4) if isinstance(v, float) else v for k, v in metrics.items()}
        print(json.dumps({"epoch": counters["epoch"], **line}), flush=True)
    if counters["epoch"] % cfg.checkpoint_every == 0:
        checkpoint("last.pt")
    if cfg.snapshot_every and counters["epoch"] % cfg.snapshot_every == 0:
        checkpoint(snapshot_name(counters["epoch"]), weights=True)
    at = f"afst-train: stopping at epoch {counters['epoch']} ({counters['frames']} decisions)"
    reason = patience_spent(cfg, counters)
    if reason is not None:
        print(f"{at}: {reason}", flush=True)
        return True
    if cfg.max_wall_time is not None and counters["wall_time"] >= cfg.max_wall_time:
        print(f"{at}: max_wall_time={cfg.max_wall_time} s used up", flush=True)
        return True
    return False


SNAPSHOTS = "snapshots"  # the run folder's subfolder of snapshot_every's checkpoints


def snapshot_name(epoch: int) -> str:
    """The run-folder path of the snapshot after ``epoch`` (``snapshot_every``)."""
    return f"{SNAPSHOTS}/epoch_{epoch:05d}.pt"


def run_snapshots(run_dir: str | Path) -> list[tuple[int, Path]]:
    """(epoch, path) of the snapshots (:func:`snapshot_name`) in ``run_dir``, by epoch."""
    found = []
    for path in (Path(run_dir) / SNAPSHOTS).glob("epoch_*.pt"):
        epoch = path.stem.removeprefix("epoch_")
        if epoch.isdigit():
            found.append((int(epoch), path))
    return sorted(found)


def asdict_summary(summary: EvalSummary) -> dict:
    """EvalSummary -> plain dict without the per-episode records (checkpoint-safe)."""
    return {k: v for k, v in asdict(summary).items() if k != "records"}
