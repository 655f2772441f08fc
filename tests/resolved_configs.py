"""Every resolved setting of every (scale, task, method) of Table I, as JSON values.

``resolved()`` lists, for each scale, task, method and ``steps`` override (None, 500, 20000),
the ``TrainConfig`` an ``ExperimentConfig`` resolves to (``train_config``), the model fields it
changes (``method_overrides``) and its context size. ``tests/golden/resolved-configs.json``
holds the list as the code resolved it before #33 turned the scale tables into data; a
refactor of how settings are stored must resolve every one of them the same
(``tests/test_layout.py``). Record again with ``python -m tests.resolved_configs``.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any

from iida_lite.envs.registry import ALL_TASKS
from iida_lite.experiments import paper
from iida_lite.experiments.scales import SCALES, ExperimentConfig

GOLDEN = Path(__file__).parent / "golden" / "resolved-configs.json"


def resolved() -> list[dict[str, Any]]:
    out = []
    for scale in SCALES:
        for task in ALL_TASKS:
            for steps in (None, 500, 20000):
                exp = ExperimentConfig(task=task, scale=scale, steps=steps, device="cpu")
                for method in paper.METHODS:
                    cfg = dataclasses.asdict(exp.train_config(method, 0))
                    out.append({"scale": scale, "task": task, "steps": steps,
                                "method": method, "n_context": exp.context_size,
                                "train": json.loads(json.dumps(cfg, default=str)),
                                "overrides": json.loads(json.dumps(
                                    exp.method_overrides(method), default=list))})
    return out


if __name__ == "__main__":
    GOLDEN.write_text(json.dumps(resolved(), indent=1) + "\n")
    print(f"wrote {GOLDEN}")
