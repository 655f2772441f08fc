"""What behaviour coverage does (``experiments.coverage``): the Humanoid's rows, floors and
ceiling on the standing policy's data beside those on the SAC policy's data, and the labels
that say whose data a row is."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from iida_lite.data.policies import policy_suffix  # noqa: E402
from iida_lite.experiments.coverage import coverage_lines, plot_coverage  # noqa: E402
from iida_lite.experiments.results import summarize, variant_label  # noqa: E402


def _block(policy: str, dr: list[float], iida: list[float]) -> dict:
    runs = [{"method": m, "seed": s, "test_mse": v}
            for m, vals in (("dr", dr), ("iida-mean", iida)) for s, v in enumerate(vals)]
    return {"config": {"task": "humanoid", "scale": "cpu", "policy": policy, "variant": ""},
            "runs": runs}


def _entry(policy: str, dr, iida, spread, ceiling) -> dict:
    block = _block(policy, dr, iida)
    c = np.asarray(ceiling, dtype=float)
    return {"block": block, "mse": summarize(block),
            "floors": {"seeds": [0, 1], "spread": np.asarray(spread, dtype=float),
                       "train_mean": 2 * np.asarray(spread, dtype=float)},
            "ceiling": {"seeds": [0, 1], "ceiling": c}}


def test_the_lines_compare_the_two_policies_data_from_their_own_numbers():
    summary = {"linear": _entry("linear", [1.0, 1.0], [0.9, 1.1], [0.1, 0.1], [0.8, 0.8]),
               "sac": _entry("sac", [2.0, 2.0], [1.0, 1.2], [1.0, 1.0], [0.5, 0.5])}
    lin, sac, both = coverage_lines(summary, "humanoid", "cpu")
    assert lin.startswith("Humanoid, cpu scale, standing-policy data (2 seeds): DR's test MSE 1")
    assert "IIDA average / DR per seed 0.90/1.10 (lower on 1 of 2)" in lin
    assert "spread is 10.0% of DR's error, the train-mean bound 20%" in lin
    assert "remove at most 20% of DR's error (oracle/DR per seed 0.80/0.80)" in lin
    assert sac.startswith("Humanoid, cpu scale, SAC-policy data (2 seeds)")
    assert "lower on 2 of 2" in sac and "spread is 50.0%" in sac
    assert "DR's test MSE is 2.00x the standing policy's" in both
    assert "goes from 20% to 50%: more of DR's error is the environment's" in both
    only = coverage_lines({"linear": summary["linear"]})
    assert len(only) == 1  # no comparison without the SAC rows
    summary["sac"]["ceiling"]["ceiling"] = np.array([0.9, 0.9])
    assert "from 20% to 10%: less of DR's error" in coverage_lines(summary)[-1]
    summary["sac"]["ceiling"]["ceiling"] = np.array([0.8, 0.8])
    assert "from 20% to 20%: the same share" in coverage_lines(summary)[-1]
    summary["sac"]["ceiling"] = None  # measured on one policy's data only: no verdict
    sac, both = coverage_lines(summary)[1:]
    assert "no ceiling measured on these data yet" in sac
    assert "not compared yet: measure the ceiling" in both and "room" not in both


def test_the_figure_draws_both_policies_and_names_them():
    summary = {"linear": _entry("linear", [1.0, 1.0], [0.9, 1.1], [0.1, 0.1], [0.8, 0.8]),
               "sac": _entry("sac", [2.0, 2.0], [1.0, 1.2], [1.0, 1.0], [0.5, 0.5])}
    fig, ax = plt.subplots()
    plot_coverage(ax, summary)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["standing-policy data", "SAC-policy data", "paper (mean)"]
    ticks = [t.get_text() for t in ax.get_xticklabels()]
    assert ticks == ["DR", "average"]  # the paper's order
    assert ax.get_yscale() == "log" and len(ax.collections) >= 4
    plt.close(fig)


def test_rows_say_whose_data_they_are():
    def label(task, policy="linear", variant=""):
        return variant_label({"config": {"task": task, "policy": policy, "variant": variant}})

    assert label("humanoid") == "standing-policy data"
    assert label("humanoid", "sac") == "SAC-policy data"
    assert label("humanoid", variant="seeds10") == "seeds10, standing-policy data"
    assert variant_label({"config": {"task": "humanoid"}}) == "standing-policy data"  # old file
    assert label("hopper") == "" and label("slide_puck", variant="dr-imaml-budget") == (
        "dr-imaml-budget")
    assert policy_suffix("linear") == "" and policy_suffix("sac") == "-sac-policy"
    with pytest.raises(ValueError, match="policy variant"):
        policy_suffix("ppo")
