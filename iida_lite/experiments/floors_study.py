"""The context-free floors of the bodies as a results file: for every body and seed, the
spread floor of the test split (``analysis.context_free_floor``: the test environments' own
spread, what no context-free model can remove) and the train-mean bound
(``analysis.train_mean_floor``: the error of predicting the training environments' mean next
state, which adds the train-to-test shift that identification can also remove).

``python -m iida_lite floors --scale cpu --seeds 0 1 2`` writes ``data/results/floors-cpu.json``;
``docs/results.md`` and notebook 08 read their floor figures from it. ``--policy sac`` measures
the floors of the data another behaviour policy collects (``floors-<scale>-sac-policy.json``).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from iida_lite.analysis.floors import context_free_floor, extrapolation, train_mean_floor
from iida_lite.checks import is_int
from iida_lite.data.policies import policy_path
from iida_lite.envs.bodies import get_body
from iida_lite.envs.registry import BODIES
from iida_lite.experiments.results_file import ResultsKind
from iida_lite.io import check_writable
from iida_lite.paths import DATA_DIR
from iida_lite.robot.dataset import task_datasets

FLOORS_FORMAT = "iida-lite-floors"
FLOORS_VERSION = 1
FLOORS_FILE = ResultsKind(FLOORS_FORMAT, FLOORS_VERSION, "floors")
"""The floors file kind (``results_file``): header, blocks, locked writes."""
load_floors = FLOORS_FILE.load


def run_floors_study(bodies: tuple[str, ...] = BODIES, scale: str = "cpu",
                     seeds: tuple[int, ...] = (0, 1, 2), command: str = "",
                     path: str | Path | None = None, progress: bool = True,
                     policy: str = "linear") -> dict[str, Any]:
    """``{"format", "version", "command", "config", "versions", "floors": {body: {seed:
    {"spread", "train_mean", "shift", "delta_ms", "max_z", "outside_share",
    "shortest_path"}}}, "wall_time_s"}`` (original units, test split; the last three are
    ``analysis.floors.extrapolation``, how far the test states reach outside the training
    ones; files made before they existed lack them), written to ``path`` after every (body,
    seed) when given. ``policy`` is the behaviour policy of the data
    (``MultiStepConfig.policy``); the config records it unless it is the standing ``"linear"``
    one, so the files made before it existed read the same."""
    bad = [b for b in bodies if b not in BODIES]
    if bad or not bodies:
        raise ValueError(f"floors are defined on relabelled bodies {list(BODIES)}; got "
                         f"{list(bodies)}")
    if not seeds or not all(is_int(s) and s >= 0 for s in seeds):
        raise ValueError(f"seeds must be ints >= 0; got {list(seeds)}")
    missing = [b for b in bodies if not policy_path(b, policy).exists()]  # checks the name
    if missing:
        raise FileNotFoundError(f"no {policy!r} behaviour policy for {missing}: "
                                f"{[str(policy_path(b, policy)) for b in missing]} do not exist")
    if path is not None:
        path = Path(path)
        check_writable(path.parent, "results")
    start = time.perf_counter()
    config = {"bodies": list(bodies), "scale": scale, "seeds": [int(s) for s in seeds],
              "split": "test", **({} if policy == "linear" else {"policy": policy})}
    out: dict[str, Any] = {**FLOORS_FILE.new(command, config),
                           "floors": {}}
    for body in bodies:
        for seed in seeds:
            data = task_datasets(body, scale, int(seed), progress, policy=policy)
            spread = context_free_floor(data["test"])
            bound = train_mean_floor(get_body(body), data["train"].params, data["test"])
            out["floors"].setdefault(body, {})[str(seed)] = {
                "spread": spread["floor"], "train_mean": bound["train_mean"],
                "shift": bound["shift"], "delta_ms": spread["delta_ms"],
                **extrapolation(data["train"], data["test"])}
            if progress:
                print(f"{body} seed {seed}: {out['floors'][body][str(seed)]}")
            out["wall_time_s"] = round(time.perf_counter() - start, 1)
            if path is not None:
                FLOORS_FILE.save(path, out)
    return out


def shipped_floors(name: str = "cpu") -> dict[str, dict[int, dict[str, Any]]]:
    """``{body: {seed: entry}}`` of the shipped ``data/results/floors-<name>.json`` (``"cpu"``,
    ``"paper"``, ``"cpu-seeds10"``, ``"cpu-sac-policy"``), {} when it is not shipped."""
    path = DATA_DIR / "results" / f"floors-{name}.json"
    if not path.exists():
        return {}
    return {body: {int(k): v for k, v in per.items()}
            for body, per in load_floors(path)["floors"].items()}
