"""Training throughput, fp32 against bf16 (issue 22): three recipes x three networks, end to end.

Recipes: (a) the cpu preset (4096 decisions per epoch, 3 + 3 passes of minibatches of 1024),
(b) the reproduce recipe (the same with 10 + 10 passes), (c) the paper's (2000 decisions per
epoch from 20 robots, 80 + 80 full-batch iterations). Networks: conf/network/ small (today's),
mid and authors. Each cell runs afst-train's real loop (afst_rl.training.bench.time_epochs),
fp32 and bf16 back to back in this one process.

The big cells would take minutes per epoch, so a cell may run fewer passes than its recipe
(``MEASURED_PASSES``) and is then extrapolated: a pass costs the same each time, so the epoch
of the recipe takes collect + EGAE + P x (policy seconds per pass) + V x (value seconds per
pass). The table says which passes were run. Run it on a quiet machine:

    .venv/bin/python experiments/bench_precision.py [--out results/precision/bench.md]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from afst_rl.training.bench import scale_passes, time_epochs

RECIPES = {  # name -> (afst-train overrides, policy passes, value passes)
    "cpu (3 + 3)": ([], 3, 3),
    "reproduce (10 + 10)": (["+experiment=reproduce", "resume=null"], 10, 10),
    "paper (80 + 80 full batch)": (["preset=paper"], 80, 80),
}
NETWORKS = ("small", "mid", "authors")
# passes actually run per (network, recipe); None = the recipe's own
MEASURED_PASSES = {
    ("mid", "reproduce (10 + 10)"): 3,
    ("mid", "paper (80 + 80 full batch)"): 4,
    ("authors", "cpu (3 + 3)"): 1,
    ("authors", "reproduce (10 + 10)"): 1,
    ("authors", "paper (80 + 80 full batch)"): 1,
}


def measure(network: str, recipe: str, precision: str, epochs: int) -> dict:
    overrides, p, v = RECIPES[recipe]
    passes = MEASURED_PASSES.get((network, recipe))
    extra = [] if passes is None else [f"policy_iters={passes}", f"value_iters={passes}"]
    run = time_epochs(
        [*overrides, f"network={network}", f"precision={precision}", *extra],
        epochs=epochs if passes is None else 1,
    )
    return {**run, **scale_passes(run, p, v), "measured_passes": passes or p}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--epochs", type=int, default=2, help="timed epochs of the cheap cells")
    ap.add_argument("--networks", nargs="+", default=list(NETWORKS), choices=NETWORKS)
    ap.add_argument("--recipes", nargs="+", default=list(RECIPES), choices=list(RECIPES))
    ap.add_argument("--out", default="results/precision/bench.md")
    a = ap.parse_args()
    import torch

    from afst_rl.cpu import describe_cpu

    lines = [
        f"torch {torch.__version__}, {torch.get_num_threads()} threads; {describe_cpu()}",
        "",
        "| network | recipe | passes run | fp32 decisions/s | bf16 decisions/s | end-to-end "
        "speed-up | passes speed-up | collect ms/epoch fp32 / bf16 |",
        "|---|---|---|---|---|---|---|---|",
    ]
    start = time.perf_counter()
    for network in a.networks:
        for recipe, (_, p, v) in RECIPES.items():
            if recipe not in a.recipes:
                continue
            fp32, bf16 = (measure(network, recipe, x, a.epochs) for x in ("fp32", "bf16"))
            run = f"{fp32['measured_passes']} + {fp32['measured_passes']}"
            run += "" if fp32["measured_passes"] == p else f" (extrapolated to {p} + {v})"
            lines.append(
                f"| {network} | {recipe} | {run} | {fp32['decisions_per_s']:.3g} | "
                f"{bf16['decisions_per_s']:.3g} | "
                f"{bf16['decisions_per_s'] / fp32['decisions_per_s']:.2f}x | "
                f"{fp32['passes_s'] / bf16['passes_s']:.2f}x | "
                f"{1e3 * fp32['collect_s']:.0f} / {1e3 * bf16['collect_s']:.0f} |"
            )
            print(lines[-1], f"({time.perf_counter() - start:.0f} s)", flush=True)
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
