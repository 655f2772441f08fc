"""Record, once, the scale label of the Table I files that were made as the CPU scale.

Four shipped single-step files were made with ``--scale paper --steps 10000`` (iMAML's with
``--steps 1000``), which is the CPU scale's data and training (iMAML: its step budget); until
#33 the tables relabelled them ``cpu`` on every read (``scales.scale_label``). This script wrote
that label into their ``config`` (``"label": "cpu"``) so the rule could be deleted from the
package: ``results.block_key`` now reads the label a file records. It keeps the rule only here,
as it was, for the record; running it again changes nothing.

    python scripts/migrate_scale_labels.py data/results/table1-*.json
"""

from __future__ import annotations

import sys

import iida_lite.experiments  # noqa: F401  (registers every results kind)
from iida_lite.envs.registry import BODIES
from iida_lite.experiments.results import RESULTS
from iida_lite.experiments.scales import scale_of


def old_label(config: dict) -> str:
    """The rule as ``scales.scale_label`` applied it before #33."""
    task, scale, steps = config.get("task"), config.get("scale"), config.get("steps")
    if scale != "paper" or task in BODIES:
        return str(scale)
    cpu = scale_of("cpu", task)
    imaml_only = list(config.get("methods", ())) == ["imaml"]
    if steps == cpu.train["steps"] or (imaml_only and steps == cpu.methods["imaml"].train[
            "steps"]):
        return "cpu"
    return str(scale)


def main(paths: list[str]) -> int:
    for path in paths:
        res = RESULTS.load(path)
        label = old_label(res["config"])
        if label != res["config"]["scale"] and res["config"].get("label") != label:
            res["config"]["label"] = label
            RESULTS.save(path, res)
            print(f"{path}: scale {res['config']['scale']!r} labelled {label!r}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
