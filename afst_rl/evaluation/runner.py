"""The episode runner, re-exported: it lives in :mod:`afst_rl.episodes`, below training and
evaluation, which both use it."""

from afst_rl.episodes import EpisodeRecord, EvalSummary, Policy, run_episodes

__all__ = ["EpisodeRecord", "EvalSummary", "Policy", "run_episodes"]
