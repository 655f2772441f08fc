"""What behaviour coverage does: a body's Table I rows, floors and ceiling on the data of its
standing policy (the shipped linear one) beside the same measurements on the data of its Soft
Actor-Critic policy (``--policy sac``: ``table1-<body>-<scale>-sac-policy.json``,
``floors-<scale>-sac-policy.json`` and the ``<body>/<scale>/sac-policy`` ceiling entry).

Only shipped files are read; nothing is trained here. Chapter 08 prints ``coverage_lines`` and
draws ``plot_coverage``; the results page prints the lines too.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from iida_lite.data.policies import (
    POLICY_DATA_LABELS,
    POLICY_VARIANTS,
    policy_suffix,
    policy_variant,
)
from iida_lite.experiments import paper
from iida_lite.experiments.ceiling_study import entry_key, shipped_ceiling
from iida_lite.experiments.floors_study import shipped_floors
from iida_lite.experiments.results import (
    course_blocks,
    in_method_order,
    paired,
    shipped_results,
    summarize,
)
from iida_lite.style import TASK_LABELS, count, method_color, short_label

POLICIES = tuple(POLICY_VARIANTS)
"""The behaviour policies a body's data can come from (``MultiStepConfig.policy``)."""


def _floors(body: str, scale: str, policy: str) -> dict[str, Any] | None:
    """``{"seeds": [int], "spread": (n,), "train_mean": (n,)}`` of the shipped floors file of
    ``scale`` and ``policy`` (squared original units), None without one."""
    per = shipped_floors(f"{scale}{policy_suffix(policy)}").get(body)
    if not per:
        return None
    seeds = sorted(per)
    return {"seeds": seeds, "spread": np.array([per[s]["spread"] for s in seeds]),
            "train_mean": np.array([per[s]["train_mean"] for s in seeds])}


def coverage_summary(body: str = "humanoid", scale: str = "cpu") -> dict[str, dict[str, Any]]:
    """Per policy with shipped Table I rows of ``body`` at ``scale`` (the block the results
    page shows, its files merged by ``results.block_key``): ``{"block", "mse" (``summarize``:
    method -> per-seed test MSE, the paper's method order), "floors" (None, or ``_floors``),
    "ceiling" (None, or the ``ceiling_summary`` entry)}``. A policy without rows is left out."""
    ceil = shipped_ceiling((body,))  # both policies: every variant
    blocks = shipped_results(f"table1-{body}-*.json", (body,))
    out = {}
    for policy in POLICIES:
        block = course_blocks(blocks, policy_variant(policy)).get((body, scale))
        if block is None:
            continue
        out[policy] = {"block": block, "mse": in_method_order(summarize(block)),
                       "floors": _floors(body, scale, policy),
                       "ceiling": ceil.get(entry_key(body, scale, policy_variant(policy)))}
    return out


def coverage_lines(summary: dict[str, dict[str, Any]], body: str = "humanoid",
                   scale: str = "cpu") -> list[str]:
    """One sentence per policy's data (DR's test MSE beside the paper's, IIDA average against
    DR per seed, the floors and the ceiling as shares of DR's error), then, with both, how the
    SAC data change DR's error and the room identification has."""
    out = []
    for policy, s in summary.items():
        dr = s["mse"].get("dr")
        if dr is None:
            continue
        n = len(dr)
        text = (f"{TASK_LABELS.get(body, body)}, {scale} scale, {POLICY_DATA_LABELS[policy]} "
                f"({count(n, 'seed')}): DR's test MSE {dr.mean():#.3g}")
        ref = paper.TABLE_I.get(body, {}).get("dr")
        if ref:
            text += f" (the paper's {ref[0] * paper.TABLE_I_SCALE[body]:#.3g})"
        if "iida-mean" in s["mse"]:
            p = paired(s["block"], "iida-mean", "dr")
            ratios = "/".join(f"{r:.2f}" for r in p["ratio"])
            text += (f"; IIDA average / DR per seed {ratios} (lower on {p['n_lower']} of "
                     f"{p['n']})")
        if s["floors"] is not None:
            spread = s["floors"]["spread"].mean() / dr.mean()
            bound = s["floors"]["train_mean"].mean() / dr.mean()
            text += (f"; the test environments' spread is {100 * spread:.1f}% of DR's error, "
                     f"the train-mean bound {100 * bound:.0f}%")
        if s["ceiling"] is not None:
            text += (f"; identification can remove at most "
                     f"{100 * (1 - s['ceiling']['ceiling'].mean()):.0f}% of DR's error "
                     f"(oracle/DR per seed "
                     + "/".join(f"{c:.2f}" for c in s["ceiling"]["ceiling"]) + ")")
        else:
            text += "; no ceiling measured on these data yet"
        out.append(text + ".")
    if {"linear", "sac"} <= set(summary) and all("dr" in s["mse"] for s in summary.values()):
        lin, sac = summary["linear"], summary["sac"]
        ratio = sac["mse"]["dr"].mean() / lin["mse"]["dr"].mean()
        line = (f"{TASK_LABELS.get(body, body)}, {scale} scale: on the SAC policy's data DR's "
                f"test MSE is {ratio:.2f}x the standing policy's")
        if lin["ceiling"] is not None and sac["ceiling"] is not None:
            a = round(100 * (1 - lin["ceiling"]["ceiling"].mean()))
            b = round(100 * (1 - sac["ceiling"]["ceiling"].mean()))
            verdict = ("the same share" if a == b
                       else f"{'more' if b > a else 'less'} of DR's error")
            line += (f", and identification's room (1 - oracle/DR) goes from {a}% to {b}%: "
                     f"{verdict} is the environment's on the SAC policy's data")
        else:
            line += ("; what identification can buy on each is not compared yet: measure the "
                     "ceiling (python -m iida_lite ceiling --tasks "
                     f"{body} --out data/results/ceiling.json)")
        out.append(line + ".")
    return out


def plot_coverage(ax: Any, summary: dict[str, dict[str, Any]], body: str = "humanoid",
                  legend: bool = True) -> list:
    """Test MSE per method (the paper's order) on each policy's data: one dot per seed, the
    mean as a short line, the standing policy's to the left (hollow) and the SAC policy's to
    the right (filled) of each method's slot, the paper's mean as a black diamond in the
    middle; log axis, squared original units. Returns the legend handles; ``legend`` draws them
    beside the axes."""
    from matplotlib.lines import Line2D

    methods = list(in_method_order({m: 0 for s in summary.values() for m in s["mse"]}))
    offsets = {"linear": -0.2, "sac": 0.2}
    for policy, s in summary.items():
        for i, m in enumerate(methods):
            if m not in s["mse"]:
                continue
            v, x = s["mse"][m], i + offsets[policy]
            face = "none" if policy == "linear" else method_color(m)
            ax.scatter(np.full(len(v), x), v, s=18, facecolors=face,
                       edgecolors=method_color(m))
            ax.hlines(v.mean(), x - 0.12, x + 0.12, color=method_color(m))
    ref = paper.TABLE_I.get(body, {})
    shown = [(i, ref[m][0] * paper.TABLE_I_SCALE[body]) for i, m in enumerate(methods)
             if ref.get(m)]
    if shown:
        ax.scatter(*zip(*shown, strict=True), marker="D", s=22, color="k", zorder=3)
    ax.set_xticks(range(len(methods)), [short_label(m) for m in methods], rotation=25,
                  ha="right")
    ax.set(yscale="log", ylabel="test MSE of s' (mixed units)")
    handles = [Line2D([], [], ls="none", marker="o", mfc="none" if p == "linear" else "0.3",
                      mec="0.3", label=POLICY_DATA_LABELS[p]) for p in summary]
    if shown:
        handles.append(Line2D([], [], ls="none", marker="D", color="k", label="paper (mean)"))
    if legend:
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.0, 1.0), frameon=False)
    return handles
