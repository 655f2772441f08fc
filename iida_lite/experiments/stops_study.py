"""The never-stopping slides study: per seed and split, how Slide Puck's slides end, and what
makes the ones that do not end at rest keep going (``analysis.stops``).

``run_stops_study(seeds)`` builds (or loads) each seed's paper-size datasets, counts end
statuses per split, re-simulates every transition that did not end at rest with wind off, tilt
off and both off, and adds the rest-force census over the parameter box (with the wind range
scaled down), so that the choice between bounding the wind and keeping the paper's range rests
on numbers. The file is ``data/results/stops-slide_puck.json``; its command is in it.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from iida_lite.analysis.stops import force_ratio_census, stop_causes
from iida_lite.checks import is_int
from iida_lite.data.single_step import DatasetConfig, build_datasets
from iida_lite.experiments.results_file import ResultsKind
from iida_lite.io import check_writable

STOPS_FORMAT = "iida-lite-stops"
STOPS_VERSION = 1
STOPS_FILE = ResultsKind(STOPS_FORMAT, STOPS_VERSION, "stops study")
"""The stops study file kind (``results_file``): header, blocks, locked writes."""
load_stops = STOPS_FILE.load


def run_stops_study(seeds: tuple[int, ...] = (0, 1, 2), census_n: int = 1000,
                    command: str = "", path: str | Path | None = None,
                    progress: bool = True) -> dict[str, Any]:
    """Status counts and stop causes of every split of every seed, plus the census.

    Returns ``{"format", "version", "command", "config", "versions", "seeds": {seed: {split:
    stop_causes(...) + "status": counts}}, "census": force_ratio_census(...), "wall_time_s"}``
    and writes it to ``path`` when given.
    """
    if not seeds or not all(is_int(s) and s >= 0 for s in seeds):
        raise ValueError(f"seeds must be ints >= 0; got {list(seeds)}")
    if not is_int(census_n) or census_n < 1:
        raise ValueError(f"census_n must be an int >= 1; got {census_n!r}")
    if path is not None:
        path = Path(path)
        check_writable(path.parent, "results")
    start = time.perf_counter()
    config = {"task": "slide_puck", "seeds": [int(s) for s in seeds], "sizes": "paper",
              "census_n": int(census_n)}
    out: dict[str, Any] = {**STOPS_FILE.new(command, config),
                           "seeds": {}}
    for seed in seeds:
        data = build_datasets(DatasetConfig.paper("slide_puck", int(seed)), progress=progress)
        per = {}
        for split, ds in data.items():
            causes = stop_causes(ds)
            per[split] = {"status": ds.status_counts(), **causes}
            if progress:
                print(f"seed {seed} {split}: {ds.status_counts()} -> {causes['variants']}")
        out["seeds"][str(seed)] = per
    out["census"] = force_ratio_census(int(census_n))
    out["wall_time_s"] = round(time.perf_counter() - start, 1)
    if path is not None:
        STOPS_FILE.save(path, out)
    return out


