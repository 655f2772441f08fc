"""Why does one data seed's validation error dwarf the others'? A diagnosis of a body's splits.

For every seed: per split (val, test), the scale of the targets (mean squared ``s' - s``), how
much of it the largest 1% of transitions hold, the paths (lengths, how many end by falling),
and DR's per-transition error on the split (the Table I model of that seed, from the cache or
retrained with the Table I settings): its mean and the share of it in the worst 1% of
transitions, with where those transitions sit (control steps before their path ends, torso
height). Writes a JSON file beside the Table I results.

    python scripts/diagnose_outlier_seed.py --task humanoid --scale paper --seeds 0 1 2 \\
        --out data/results/diagnosis-humanoid-paper.json
"""

from __future__ import annotations

import argparse
import shlex
import sys

import numpy as np

from iida_lite.experiments.scales import ExperimentConfig
from iida_lite.experiments.table1 import task_datasets
from iida_lite.io import file_header, write_json
from iida_lite.train.cached import train_method
from iida_lite.train.loop import evaluation_seed, per_transition_mse


def steps_to_end(dataset) -> np.ndarray:
    """Control steps from each transition to the end of its path, ``(M,)``; every
    environment's block replays the same paths in the same order."""
    lengths = np.asarray(dataset.meta["path_lengths"], dtype=np.int64)
    one = np.concatenate([np.arange(n)[::-1] for n in lengths])
    return np.tile(one, dataset.n_envs)


def in_fallen_paths(dataset) -> np.ndarray:
    """``(M,)`` True for transitions of paths that ended by falling (``meta["terminated"]``)."""
    lengths = np.asarray(dataset.meta["path_lengths"], dtype=np.int64)
    fell = np.asarray(dataset.meta["terminated"], dtype=bool)
    return np.tile(np.repeat(fell, lengths), dataset.n_envs)


def top_share(values: np.ndarray, fraction: float = 0.01) -> float:
    """Share of ``values.sum()`` held by its largest ``fraction`` of entries."""
    v = np.sort(np.asarray(values, dtype=np.float64))[::-1]
    k = max(1, int(round(fraction * v.size)))
    return float(v[:k].sum() / v.sum())


def diagnose(task: str, scale: str, seeds: list[int]) -> dict:
    exp = ExperimentConfig(task=task, methods=("dr",), seeds=tuple(seeds), scale=scale)
    out = {}
    for seed in seeds:
        data = task_datasets(task, scale, seed, progress=False)
        cfg = exp.train_config("dr", seed, data["val"]).replace(progress=False)
        model = train_method("dr", data["train"], data["val"], cfg, seed,
                             exp.method_overrides("dr"), cache=True).model
        per = {"train": {"terminated": list(map(bool, data["train"].meta["terminated"]))}}
        for split in ("val", "test"):
            d = data[split]
            delta = ((d.next_states - d.states) ** 2).mean(axis=1)
            err = per_transition_mse(model, d, exp.context_size, seed=evaluation_seed(seed))
            worst = np.argsort(err)[::-1][:max(1, int(round(0.01 * err.size)))]
            to_end, fallen = steps_to_end(d), in_fallen_paths(d)
            per[split] = {
                "n_transitions": int(d.n_transitions),
                "path_lengths": list(map(int, d.meta["path_lengths"])),
                "terminated": list(map(bool, d.meta["terminated"])),
                "delta_ms": float(delta.mean()), "delta_top1pct_share": top_share(delta),
                "dr_mse": float(err.mean()), "dr_top1pct_share": top_share(err),
                "dr_mse_without_top1pct": float(np.delete(err, worst).mean()),
                "dr_mse_without_fallen_paths": float(err[~fallen].mean()),
                "dr_mse_fallen_paths": float(err[fallen].mean()) if fallen.any() else None,
                "worst_steps_to_end_median": float(np.median(to_end[worst])),
                "worst_torso_height_median_m": float(np.median(d.states[worst, 2])),
                "all_torso_height_median_m": float(np.median(d.states[:, 2])),
            }
        out[str(seed)] = per
        print(f"seed {seed}: " + "; ".join(
            f"{s} DR MSE {v['dr_mse']:.2e} (top 1% holds {100 * v['dr_top1pct_share']:.0f}%, "
            f"{v['worst_steps_to_end_median']:.0f} steps before the end), targets "
            f"{v['delta_ms']:.2e}, terminated {sum(v['terminated'])}/{len(v['terminated'])}"
            for s, v in per.items() if s != "train"), flush=True)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--task", default="humanoid", choices=["hopper", "swimmer", "humanoid"])
    p.add_argument("--scale", default="paper", choices=["cpu", "paper"])
    p.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)
    res = diagnose(args.task, args.scale, args.seeds)
    if args.out:
        argv_used = sys.argv[1:] if argv is None else list(argv)
        command = "python scripts/diagnose_outlier_seed.py " + " ".join(map(shlex.quote,
                                                                             argv_used))
        write_json(args.out, {**file_header("iida-lite-diagnosis", 1, command, vars(args)),
                              "seeds": res})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
