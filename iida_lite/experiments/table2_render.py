"""Table II as text: the rows beside the paper's, intervals, paired differences against DR
and iMAML, and the oracle's interval (``summarize_table2``'s numbers)."""

from __future__ import annotations

from typing import Any

import numpy as np

from iida_lite.experiments import paper
from iida_lite.experiments.table2_stats import best_iida, best_val, summarize_table2


def render_table2(res: dict[str, Any]) -> str:
    """Table II beside the paper's: success rate and mean miss per row, intervals, paired
    differences against DR, and the finding the paper reports."""
    s = summarize_table2(res)
    cfg = res["config"]
    start = {"fresh": "fresh starts", "goal_slide": "goal slides' starts"}[cfg.get("start",
                                                                                "goal_slide")]
    lines = [f"Table II (simulated arm, task v{res.get('task_version', 1)}, {cfg['preset']} "
             f"noise, camera {'on' if cfg['use_camera'] else 'off'}, {start}; N = "
             f"{cfg['n_context']}; success = {cfg.get('judge', 'true')} end within "
             f"{100 * paper.SUCCESS_RADIUS_M:.0f} cm)",
             f"  {'row':<18}{'success %':>10}{'95% CI*':>16}{'miss cm':>9}{'95% CI*':>14}"
             f"{'<2 cm %':>8}{'true %':>7}{'seeds':>6}{'best-val %':>12}{'paper %':>9}   vs DR "
             "per seed "
             "(points)"]
    for row, e in s.items():
        ref = paper.TABLE_II_OVERALL.get(row)
        true_end = f"{e['success_true']:.1f}" if "success_true" in e else "—"
        vs = ("" if "vs_dr_per_seed" not in e else
              " ".join(f"{d:+.1f}" for d in e["vs_dr_per_seed"]) +
              f"  ({e['vs_dr_agree']}/{len(e['vs_dr_seeds'])} agree)")
        lines.append(f"  {row:<18}{e['success']:>10.1f}  [{e['success_ci'][0]:5.1f}, "
                     f"{e['success_ci'][1]:5.1f}]{e['miss_cm']:>9.1f}  [{e['miss_ci'][0]:4.1f}, "
                     f"{e['miss_ci'][1]:4.1f}]{e['success_2cm']:>8.1f}"
                     f"{true_end:>7}{e['n_seeds']:>6}"
                     f"{best_val(e):>12}{(f'{ref:.1f}' if ref is not None else '—'):>9}   {vs}")
    best = best_iida(s)
    if best is not None and "dr" in s:
        for base, label in (("dr", "DR"), ("imaml", "iMAML")):
            if base not in s:
                continue
            gap = float(np.mean(s[best].get(f"vs_{base}_per_seed", [np.nan])))  # paired seeds
            lines.append(f"  best IIDA ({best}) vs {label}: {gap:+.1f} points "
                         f"({s[best].get(f'vs_{base}_agree', 0)}/"
                         f"{len(s[best].get(f'vs_{base}_seeds', []))} seeds agree; paper: "
                         f"{paper.TABLE_II_OVERALL[best] - paper.TABLE_II_OVERALL[base]:+.1f} "
                         f"for {best})")
    if "oracle" in s:
        lo = s["oracle"]["success_ci"][0]
        above = [r for r, e in s.items() if r != "oracle" and e["success"] > s["oracle"][
            "success_ci"][1]]
        lines.append(f"  oracle interval lower bound {lo:.1f}%; rows above the oracle's "
                     f"interval: {above or 'none'}")
    lines.append("  * 95% bootstrap interval over goals (goals of one object are correlated); "
                 "<2 cm: the same trials at a 2 cm radius; true %: success judged on the "
                 "simulator's true end")
    return "\n".join(lines)
