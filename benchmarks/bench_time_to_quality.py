"""Time-to-quality on Slide Puck: wall time until IIDA-average's validation MSE falls below half
of DR's best validation MSE.

    python benchmarks/bench_time_to_quality.py            # smoke-size data (seconds)
    python benchmarks/bench_time_to_quality.py --full     # paper-size data (minutes)

DR is trained first for ``--dr-steps`` steps; its best validation MSE sets the threshold. Then
IIDA (average pooling) trains until it reaches half of it, and the script prints both wall times
and their ratio.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_training import time_to_quality  # noqa: E402

from iida_lite.data.single_step import DatasetConfig, build_datasets  # noqa: E402
from iida_lite.models.registry import make_model  # noqa: E402
from iida_lite.train.loop import TrainConfig, fit  # noqa: E402


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--full", action="store_true", help="paper-size Slide Puck data")
    p.add_argument("--dr-steps", type=int, default=3000)
    p.add_argument("--max-seconds", type=float, default=600.0)
    p.add_argument("--device", default="auto")
    args = p.parse_args(argv)
    data = build_datasets(DatasetConfig.for_mode("slide_puck", smoke=not args.full))
    dr = make_model("dr", 2, 2, seed=0)
    res = fit(dr, data["train"], data["val"],
              TrainConfig(steps=args.dr_steps, eval_every=100, device=args.device))
    threshold = 0.5 * res.best_val_mse
    q = time_to_quality("iida-mean", data["train"], data["val"], threshold,
                        TrainConfig(steps=50_000, eval_every=100, max_seconds=args.max_seconds,
                                    device=args.device))
    print(f"DR: best val MSE {res.best_val_mse:.3e} after {res.wall_time_s:.1f} s "
          f"({args.dr_steps} steps)")
    if q.seconds is None:
        print(f"IIDA-average did not reach {threshold:.3e} within {args.max_seconds:.0f} s "
              f"(best {q.best_val_mse:.3e})")
    else:
        print(f"IIDA-average reached half of DR's best ({threshold:.3e}) after {q.seconds:.1f} s "
              f"({q.steps} steps); ratio to DR's training time {q.seconds / res.wall_time_s:.2f}")


if __name__ == "__main__":
    main()
