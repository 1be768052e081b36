"""The episode runner: run the first E episodes of a scenario's seeded stream with a policy.

It sits below both training (validation) and evaluation (the paper's tables), which import it.

Episode i of (scenario, seed) is the same task on every run and for every batch size; a
deterministic policy (the Gaussian mean, by default) therefore gives the same result every time.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from afst_rl import keys

Policy = Callable[[TensorDictBase], TensorDictBase]  # writes "action" into the TensorDict

# The evaluation episode streams (seeds), which no training run may draw from
VALIDATION_SEED = 10_000  # a training run's validation episodes (its eval_seed's default)
TEST_SEED = 100_000  # the test episodes of the paper's tables (afst-eval's default seed)


@dataclass
class EpisodeRecord:
    """Outcome of one evaluation episode (simulated seconds, metres, wall seconds)."""

    index: int
    arrived: bool
    collided: bool
    timeout: bool
    sim_time: float
    path_length: float
    decisions: int
    planning_time: float
    poses: np.ndarray | None = None  # [K + 1, 3] start pose of every executed arc, and the end pose
    commands: np.ndarray | None = None  # [K, 3] executed (v, omega, tau) of every arc
    # the episode ended by contact with a person (a moving disc of the env's crowd) rather than
    # a wall; None: the episode had no people
    people_collided: bool | None = None
    # [D + 1, P, 3] (x [m], y [m], radius [m]) of the P people at each of the D decisions and
    # at the end (recorded episodes with people only)
    crowd: np.ndarray | None = None


def outcome_text(arrived: bool, collided: bool, people_collided: bool | None = None) -> str:
    """'arrived', 'collision' ('collision with a person' when ``people_collided``) or 'timeout'."""
    if arrived:
        return "arrived"
    if collided:
        return "collision with a person" if people_collided else "collision"
    return "timeout"


EPISODE_COLUMNS = (
    "method",
    "scenario",
    "seed",
    "index",
    "outcome",
    "people_collided",
    "decisions",
    "sim_time",
    "path_length",
)


def episode_row(method: str, scenario: str, record: EpisodeRecord, seed: int) -> dict:
    """One row of an evaluation's episodes.csv: the seed of the episode's stream and its index
    in it, its outcome (arrived | collision | timeout), whether a person hit the robot (empty
    without people), decisions, simulated time [s] and path length [m]. Rows of two evaluations
    pair up by (scenario, seed, index) (the same episode), for paired comparisons."""
    people = "" if record.people_collided is None else int(record.people_collided)
    return {
        "method": method,
        "scenario": scenario,
        "seed": seed,
        "index": record.index,
        "outcome": outcome_text(record.arrived, record.collided),
        "people_collided": people,
        "decisions": record.decisions,
        "sim_time": record.sim_time,
        "path_length": record.path_length,
    }


@dataclass
class EvalSummary:
    """Aggregate metrics of the paper's tables (reach time/length over successful episodes)."""

    episodes: int
    success_rate: float
    collision_rate: float
    timeout_rate: float
    reach_time: float
    trajectory_length: float
    decisions: float
    planning_time: float
    # the fraction of episodes that ended by contact with a person (also in collision_rate);
    # None when no episode had people
    people_collision_rate: float | None = None
    records: list[EpisodeRecord] = field(default_factory=list, repr=False)

    @classmethod
    def from_records(cls, records: list[EpisodeRecord]) -> EvalSummary:
        ok = [r for r in records if r.arrived]
        n = max(len(records), 1)
        nan = float("nan")
        crowded = [r for r in records if r.people_collided is not None]
        return cls(
            episodes=len(records),
            success_rate=len(ok) / n,
            collision_rate=sum(r.collided for r in records) / n,
            timeout_rate=sum(r.timeout for r in records) / n,
            reach_time=float(np.mean([r.sim_time for r in ok])) if ok else nan,
            trajectory_length=float(np.mean([r.path_length for r in ok])) if ok else nan,
            decisions=float(np.mean([r.decisions for r in ok])) if ok else nan,
            planning_time=float(np.mean([r.planning_time for r in records])) if records else nan,
            people_collision_rate=sum(r.people_collided for r in crowded) / n if crowded else None,
            records=records,
        )

    def row(self) -> dict[str, float]:
        """The metrics of a result row (the columns of afst-eval's Table II after method and
        scenario), plus ``people_collision_rate`` only when the episodes had people."""
        row = {
            "episodes": self.episodes,
            "success_rate": self.success_rate,
            "reach_time": self.reach_time,
            "trajectory_length": self.trajectory_length,
            "decisions": self.decisions,
            "planning_time": self.planning_time,
            "collision_rate": self.collision_rate,
            "timeout_rate": self.timeout_rate,
        }
        if self.people_collision_rate is not None:
            row["people_collision_rate"] = self.people_collision_rate
        return row


def navigation_env(env: EnvBase) -> EnvBase:
    """The NavigationEnv an evaluation runs, under its wrappers: a TransformedEnv's
    ``base_env``, then a GO-DWA SubgoalEnv's ``base`` (the first one with ``crowd_state``)."""
    base = env.base_env if hasattr(env, "base_env") else env
    for _ in range(4):  # bound: a wrapper of a wrapper at most
        if hasattr(base, "crowd_state") or not hasattr(base, "base"):
            break
        base = base.base
    return base


def has_crowd(env: EnvBase) -> bool:
    """Whether the NavigationEnv under ``env`` has moving people (``crowd=K``, K > 0)."""
    crowd = getattr(navigation_env(env), "crowd", None)
    return crowd is not None and crowd.count > 0


def crowd_hit(env: EnvBase) -> torch.Tensor | None:
    """[N] bool: the last step's collision of each robot was with a person, not a wall (the
    NavigationEnv's ``last_crowd_hit``), or None: the env has no people, or it is a wrapper
    that drives several NavigationEnv steps per step without a ``last_crowd_hit`` of its own
    (GO-DWA's SubgoalEnv: the NavigationEnv's flag tells of the last of them only, which for a
    robot that collided earlier in the decision is a later step, standing)."""
    if not has_crowd(env):
        return None
    outer = env.base_env if hasattr(env, "base_env") else env
    return getattr(outer, "last_crowd_hit", None)


def run_episodes(
    env: EnvBase,
    policy: Policy,
    episodes: int,
    deterministic: bool = True,
    record_paths: int = 0,
    progress: Callable[[int], None] | None = None,
    sample_seed: int = 0,
) -> EvalSummary:
    """Run episodes 0 .. episodes-1 of ``env``'s stream (``env`` freshly seeded, any batch size).

    Args:
        env: a (possibly transformed) NavigationEnv; its robots take episode indices in order.
        policy: TensorDict -> TensorDict with ``"action"`` (raw action if ``env`` is transformed).
        episodes: how many episodes.
        deterministic: act with the distribution's mode/mean instead of sampling.
        record_paths: keep poses and commands (and where the people were at each decision,
            with a crowd) of the first this-many episodes (for figures).
        progress: called with the number of finished episodes after each step.
        sample_seed: seeds the action noise when sampling (``deterministic=False``), so a
            rerun with the same batch size gives the same episodes; torch's global generator
            is left as it was.
    """
    if deterministic:
        return _run_episodes(
            env, policy, episodes, ExplorationType.DETERMINISTIC, record_paths, progress
        )
    with torch.random.fork_rng():
        torch.manual_seed(sample_seed)
        return _run_episodes(env, policy, episodes, ExplorationType.RANDOM, record_paths, progress)


def _run_episodes(env, policy, episodes, exploration, record_paths, progress) -> EvalSummary:
    base = env.base_env if hasattr(env, "base_env") else env
    n = base.num_envs
    records: dict[int, EpisodeRecord] = {}
    planning = torch.zeros(n, dtype=torch.float64)
    paths: dict[int, list] = {}
    core = navigation_env(env)
    people = has_crowd(env)  # the robots meet people: record them, tell them from walls
    crowds: dict[int, list] = {}  # episode -> people [P, 3] at each decision (recorded ones)
    td = env.reset()
    for _ in range(episodes * (base.max_decisions + 1)):  # bound: every episode ends by truncation
        idx = td[keys.EPISODE].reshape(n).tolist()
        if people and record_paths:  # the people at this decision
            _snapshot(core, idx, record_paths, records, crowds)
        t0 = time.perf_counter()
        with torch.no_grad(), set_exploration_type(exploration):
            td = policy(td)
        planning += (time.perf_counter() - t0) / n
        td = env.step(td)
        planning += base.last_planning_s  # planning inside the env's step (GO-DWA's DWA)
        nxt = td[keys.NEXT]
        if record_paths:
            segments = base.last_segments  # [N, K, 6]: (pose before the arc, v, omega, tau)
            for i, e in enumerate(idx):
                if e < record_paths and e not in records:
                    paths.setdefault(e, []).append(segments[i].numpy().copy())
        done = nxt[keys.DONE].reshape(n)
        hit = crowd_hit(env) if people else None
        if people and record_paths and done.any():  # and where the episodes end
            _snapshot(core, idx, record_paths, records, crowds, done.tolist())
        for i in done.nonzero().squeeze(-1).tolist():
            e = idx[i]
            if e >= episodes or e in records:
                continue
            poses = commands = None
            if e in paths:
                segs = np.concatenate(paths[e])
                poses = np.concatenate([segs[:, :3], nxt[keys.POSE][i].numpy()[None]])
                commands = segs[:, 3:]
            collided = bool(nxt[keys.COLLISION][i, 0])
            records[e] = EpisodeRecord(
                index=e,
                arrived=bool(nxt[keys.ARRIVAL][i, 0]),
                collided=collided,
                timeout=bool(nxt[keys.TRUNCATED][i, 0]),
                sim_time=float(nxt[keys.SIM_TIME][i, 0]),
                path_length=float(nxt[keys.PATH_LENGTH][i, 0]),
                decisions=int(nxt[keys.DECISIONS][i, 0]),
                planning_time=float(planning[i]),
                poses=poses,
                commands=commands,
                people_collided=None if hit is None else collided and bool(hit[i]),
                crowd=np.stack(crowds.pop(e)) if e in crowds else None,
            )
        planning[done] = 0.0
        if progress is not None:
            progress(len(records))
        if len(records) >= episodes:
            break
        td = nxt.clone(False)
        if done.any():
            td["_reset"] = done.unsqueeze(-1)
            td = env.reset(td)
    return EvalSummary.from_records([records[e] for e in sorted(records)])


def _snapshot(core, idx, record_paths, records, crowds, only=None) -> None:
    """Append the people [P, 3] (x, y, radius) now of each robot's recorded, unfinished episode
    (of the robots where ``only`` is True, if given) to ``crowds``."""
    rows = [
        (i, e)
        for i, e in enumerate(idx)
        if e < record_paths and e not in records and (only is None or only[i])
    ]
    if rows:
        state = core.crowd_state()  # [N, P, 3]
        for i, e in rows:
            crowds.setdefault(e, []).append(state[i].numpy().copy())
