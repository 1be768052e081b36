"""The simulator with episodes drawn inline or in the env's worker thread (issue 22),
interleaved in one process: N = 256 robots, Mode1 (resets included) and Mode2 (0.1 s steps).
Run on a quiet machine (with OMP_WAIT_POLICY=ACTIVE, as a training run alone gets it):

    .venv/bin/python experiments/bench_env_ab.py [--rounds 3] [--seconds 4]
"""

from __future__ import annotations

import argparse
import statistics

from afst_rl.cpu import configure_threads, describe_cpu
from afst_rl.evaluation.bench import bench_env

VARIANTS = {"inline draw": False, "worker-thread draw": True}  # name -> draw_in_thread


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--seconds", type=float, default=4.0)
    p.add_argument("--num-envs", type=int, default=256)
    a = p.parse_args()
    configure_threads(0, who="bench_env_ab")
    print(describe_cpu())
    for mode in ("mode1", "mode2"):
        rows: dict[str, list[dict]] = {k: [] for k in VARIANTS}
        for _ in range(a.rounds):
            for name, thread in VARIANTS.items():
                rows[name].append(
                    bench_env(a.num_envs, mode=mode, seconds=a.seconds, draw_in_thread=thread)
                )
        print(f"\n{mode}, N = {a.num_envs}, median of {a.rounds} interleaved rounds")
        print("| variant | decisions/s (resets included) | step only | reset ms per robot |")
        print("|---|---|---|---|")
        for name, runs in rows.items():
            med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
            each = " / ".join(f"{r['decisions_per_s']:.0f}" for r in runs)
            print(
                f"| {name} | {med['decisions_per_s']:.0f} ({each}) | "
                f"{med['step_decisions_per_s']:.0f} | {med['reset_ms']:.3f} |"
            )


if __name__ == "__main__":
    main()
