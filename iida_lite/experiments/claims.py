"""The claims ledger: one row per claim of the paper, our evidence from the shipped results files,
a computed verdict and the command that would settle what is untested.

Verdicts come from per-seed signs (seeds are data seeds, so seed ``k`` of two methods saw the
same data), never typed: **reproduced** when every seed (or every (seed, model) pair the claim
covers) agrees with the paper, **contradicted** when none does, **partly** otherwise, and
**untested** when the files the claim needs are not shipped. A magnitude claim (the 63%
average reduction) is judged by a percentile bootstrap interval over seeds: reproduced when it
covers the paper's value, partly when it excludes it but lies on the paper's side of zero,
contradicted when it lies on the other side. Three seeds make "every seed agrees" weak evidence;
the ledger says how many seeds each row has.

``python scripts/make_docs.py`` writes ``docs/claims.md`` (with the results page and the
README's headline); ``tests/test_readme_numbers.py`` checks that the page holds exactly what
this module generates from the shipped files.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from iida_lite.data.policies import policy_data_label, policy_suffix, policy_variant
from iida_lite.experiments import paper
from iida_lite.experiments.ceiling_study import shipped_ceiling
from iida_lite.experiments.k_sweep import k_table, shipped_k_sweep
from iida_lite.experiments.latent_study import load_study, summary
from iida_lite.experiments.results import (
    block_key,
    bootstrap_mean,
    course_blocks,
    interval_sentence,
    paired,
    paired_interval,
    per_seed,
    shipped_files,
    shipped_results,
)
from iida_lite.experiments.table2 import load_table2
from iida_lite.experiments.table2_stats import summarize_table2
from iida_lite.style import TASK_LABELS, method_label

VERDICTS = ("reproduced", "partly", "contradicted", "untested")


@dataclass(frozen=True)
class Claim:
    """One row of the ledger.

    Attributes:
        claim: the paper's claim, in a few words.
        where: where the paper makes it (section, table or figure).
        evidence: what our shipped files say (computed text).
        verdict: one of ``VERDICTS``.
        settle: the command that would test it (untested rows) or strengthen it ("" if none).
    """

    claim: str
    where: str
    evidence: str
    verdict: str
    settle: str = ""


def sign_verdict(n_agree: int, n: int) -> str:
    """``reproduced`` if all ``n`` agree, ``contradicted`` if none, ``partly`` otherwise,
    ``untested`` when ``n == 0``."""
    if n == 0:
        return "untested"
    return "reproduced" if n_agree == n else "contradicted" if n_agree == 0 else "partly"


def interval_verdict(low: float, high: float, claimed: float) -> str:
    """A magnitude claim against a bootstrap interval ``[low, high]`` (see the module
    docstring); ``claimed`` > 0 is the paper's value."""
    if low <= claimed <= high:
        return "reproduced"
    return "partly" if low > 0 else "contradicted" if high < 0 else "partly"


def _best(block: dict[str, Any], methods: tuple[str, ...]) -> str | None:
    """The method of ``methods`` with the lowest mean test MSE in ``block``."""
    runs: dict[str, list[float]] = {}
    for r in block["runs"]:
        if r["method"] in methods:
            runs.setdefault(r["method"], []).append(r["test_mse"])
    return min(runs, key=lambda m: float(np.mean(runs[m]))) if runs else None


def _lower(block: dict[str, Any], method: str | None, refs: tuple[str, ...]
           ) -> tuple[int, int, str]:
    """Seeds on which ``method`` is below every one of ``refs`` (paired), and a text."""
    if method is None:
        return 0, 0, "no runs"
    pairs = [paired(block, method, r) for r in refs]
    if any(p is None for p in pairs):
        return 0, 0, "no shared seeds"
    seeds = sorted(set.intersection(*(set(p["seeds"]) for p in pairs)))
    ok = sum(all(p["diff"][p["seeds"].index(s)] < 0 for p in pairs) for s in seeds)
    ratios = ", ".join(f"{np.mean([p['ratio'][p['seeds'].index(s)] for p in pairs]):.2f}"
                       for s in seeds)
    over = ", mean over the baselines" if len(refs) > 1 else ""
    return ok, len(seeds), (f"lower on {ok} of {len(seeds)} seeds (MSE ratio per seed{over} "
                            f"{ratios})")


def _paper_ratio(task: str, method: str | None, refs: tuple[str, ...]) -> str:
    """``"; the paper's ratio 0.28"``: the paper's Table I mean of ``method`` over the lowest
    of ``refs``' (the effect size a sign count does not show), "" where it gives none."""
    row = paper.TABLE_I.get(task, {})
    known = [row[r][0] for r in refs if row.get(r)]
    if method is None or not row.get(method) or not known:
        return ""
    return f"; the paper's ratio {row[method][0] / min(known):.2f}"


def _label(m: str) -> str:
    return method_label(m)


def _task(t: str) -> str:
    return TASK_LABELS.get(t, t)


def table1_claims(blocks: dict[tuple[str, str], dict[str, Any]],
                  policy: str = "linear") -> list[Claim]:
    """IIDA beats DR and iMAML on every task; IIDA against explicit identification where the
    paper compares them. ``policy``: the behaviour policy of the blocks' data (the Humanoid's
    SAC-policy rows are claims of their own, named after their data)."""
    rows = []
    for (task, scale), block in sorted(blocks.items(), key=lambda kv: (
            list(TASK_LABELS).index(kv[0][0]) if kv[0][0] in TASK_LABELS else 99, kv[0][1])):
        present = {r["method"] for r in block["runs"]}
        refs = tuple(m for m in ("dr", "imaml") if m in present)
        best = _best(block, paper.IIDA)
        ok, n, text = _lower(block, best, refs)
        where = "§V-A, Table I" if task in ("slide_puck", "push_box") else (
            "§V-B, Table I" if task != "robot_slide" else "§V-B robot, Table I")
        data = policy_data_label(task, policy)
        at = ", ".join([f"{scale} scale"] + ([data] if data and policy != "linear" else []))
        present_methods = " ".join(m for m in paper.METHODS if m in present)
        settle = (f"python -m iida_lite reproduce --scale {scale} --only table1-{task}"
                  if policy == "linear" else
                  f"python -m iida_lite table1 --task {task} --scale {scale} --policy {policy}"
                  f" --methods {present_methods} --seeds 0 1 2 --out data/results/"
                  f"table1-{task}-{scale}{policy_suffix(policy)}.json")
        rows.append(Claim(
            f"{_task(task)} ({at}): IIDA has lower error than the context-free "
            "baselines", where,
            f"{at}: the best IIDA encoder, {_label(best or '?')}, against "
            f"{' and '.join(_label(r) for r in refs)}: {text}{_paper_ratio(task, best, refs)}",
            sign_verdict(ok, n), settle))
        if "explicit" in present and task != "robot_slide":
            ok, n, text = _lower(block, best, ("explicit",))
            claim = {"push_box": "Push Box: IIDA does not beat explicit ID",
                     "slide_puck": "Slide Puck: the RNN beats explicit ID"}.get(
                task, f"{_task(task)} ({at}): IIDA beats explicit ID")
            if task == "slide_puck":
                ok, n, text = _lower(block, "iida-lstm", ("explicit",))
            if task == "push_box":
                ok = n - ok  # the paper's direction: explicit ID lower
                text = text.replace("lower on", "IIDA lower on")
            mine = "iida-lstm" if task == "slide_puck" else best
            rows.append(Claim(claim, "§V-A" if task in ("slide_puck", "push_box") else "§V-B",
                              f"{at}: {text}{_paper_ratio(task, mine, ('explicit',))}",
                              sign_verdict(ok, n)))
    return rows


def many_seed_claims() -> list[Claim]:
    """IIDA average against DR on the many-seed files (``--variant seeds10``): reproduced when
    the bootstrap interval of the paired relative difference lies below zero, contradicted
    above it, partly when it covers zero."""
    rows = []
    for block in shipped_results("table1-*-seeds10.json"):
        task, scale, *_ = block_key(block)
        iv = paired_interval(block, "iida-mean", "dr")
        if iv is None:
            continue
        if not np.isfinite(iv["low"]):
            verdict = "untested"
        else:
            verdict = ("reproduced" if iv["high"] < 0 else "contradicted" if iv["low"] > 0
                       else "partly")
        rows.append(Claim(f"{_task(task)}: IIDA beats DR, on many seeds", "§V-B, Table I",
                          f"{scale} scale: " + interval_sentence("iida-mean", "dr", iv),
                          verdict, f"python -m iida_lite table1 --task {task} --scale {scale} "
                          "--methods dr iida-mean --seeds 0 1 2 3 4 5 6 7 8 9 --variant seeds10"))
    return rows


def k_sweep_claims() -> list[Claim]:
    """"IIDA beats explicit ID" at the largest number of training environments of the sweep
    (``k_sweep``), paired by seed, per body."""
    res = shipped_k_sweep()
    settle = ("python -m iida_lite ksweep --bodies swimmer humanoid --ks 10 30 100 --seeds 0 1 2 "
              "--out data/results/ksweep-cpu.json")
    if res is None:
        return [Claim("IIDA beats explicit ID with many training environments", "§V-B",
                      "no training-environment sweep shipped", "untested", settle)]
    rows = []
    for body, per in k_table(res).items():
        iida, expl = per.get("iida-mean", {}), per.get("explicit", {})
        ks = sorted(set(iida) & set(expl))
        if not ks:
            continue
        counts = []
        for k in ks:
            shared = sorted(set(iida[k]) & set(expl[k]))
            counts.append((k, sum(iida[k][s] < expl[k][s] for s in shared), len(shared)))
        k, ok, n = counts[-1]
        rows.append(Claim(f"{_task(body)}: IIDA beats explicit ID with many training "
                          "environments", "§V-B", "CPU scale, IIDA average below explicit ID: "
                          + ", ".join(f"K = {k_}: {a} of {b} seeds" for k_, a, b in counts)
                          + f"; verdict at the largest K = {k}", sign_verdict(ok, n), settle))
    return rows


def average_reduction_claim(blocks: dict[tuple[str, str], dict[str, Any]]) -> Claim:
    """The 63% average multi-step reduction (best IIDA against the better of DR and iMAML)."""
    claim, where = "an average 63% lower error on the multi-step bodies", "§I, §V-B"
    per_body = []
    for body in ("hopper", "swimmer", "humanoid"):
        block = blocks.get((body, "cpu"))
        if block is None:
            return Claim(claim, where, f"no CPU-scale {body} file", "untested",
                         f"python -m iida_lite table1 --task {body} --scale cpu")
        best = _best(block, paper.IIDA)
        table = per_seed(block)
        seeds = sorted(set(table[best]) & set(table.get("dr", {})) & set(table.get("imaml", {})))
        per_body.append({s: 1 - table[best][s] / min(table["dr"][s], table["imaml"][s])
                         for s in seeds})
    seeds = sorted(set.intersection(*(set(p) for p in per_body)))
    if not seeds:
        return Claim(claim, where, "no seed shared by the three bodies", "untested")
    avg = np.array([np.mean([p[s] for p in per_body]) for s in seeds])
    lo, hi = bootstrap_mean(avg)
    claimed = 0.63
    return Claim(claim, where,
                 f"CPU scale, {len(seeds)} seeds: mean reduction over the three bodies "
                 f"{100 * avg.mean():.0f}% (per seed " + ", ".join(f"{100 * a:.0f}%" for a in avg)
                 + f"), 95% bootstrap interval over seeds [{100 * lo:.0f}%, {100 * hi:.0f}%]",
                 interval_verdict(lo, hi, claimed),
                 "python -m iida_lite table1 --task swimmer --scale cpu "
                 "--seeds 0 1 2 3 4 5 6 7 8 9")


def hopper_least_claim() -> Claim:
    """Hopper varies least: its identification ceiling leaves the largest share of DR's error."""
    claim, where = "the Hopper's dynamics vary least (smallest DR-IIDA gap)", "§V-B"
    ceil = shipped_ceiling(("hopper", "swimmer", "humanoid"))
    keys = [f"{b}/cpu" for b in ("hopper", "swimmer", "humanoid")]
    settle = "python -m iida_lite ceiling --tasks hopper swimmer humanoid --out " \
             "data/results/ceiling.json"
    if any(k not in ceil for k in keys):
        return Claim(claim, where, "the CPU-scale ceiling of the three bodies is not shipped",
                     "untested", settle)
    per = {k: dict(zip(ceil[k]["seeds"], ceil[k]["ceiling"], strict=True)) for k in keys}
    seeds = sorted(set.intersection(*(set(p) for p in per.values())))
    ok = sum(per[keys[0]][s] > max(per[keys[1]][s], per[keys[2]][s]) for s in seeds)
    text = "; ".join(f"seed {s}: " + ", ".join(f"{_task(k.split('/')[0])} {per[k][s]:.2f}"
                                                for k in keys) for s in seeds)
    return Claim(claim, where, f"oracle/DR ceiling (closest to 1 = least to gain), CPU scale: "
                 f"Hopper's is the largest on {ok} of {len(seeds)} seeds ({text})",
                 sign_verdict(ok, len(seeds)))


def table2_claims() -> list[Claim]:
    """Table II: IIDA reaches more goals than DR and iMAML; DR more than iMAML."""
    files = shipped_files("table2-*.json")
    if not files:
        return [Claim("IIDA reaches more goals than DR and iMAML", "Table II", "no Table II file",
                      "untested", "python -m iida_lite table2")]
    s = summarize_table2(load_table2(files[0]))
    best = max((m for m in paper.IIDA if m in s), key=lambda m: s[m]["success"])
    rows = []
    dr = s[best].get("vs_dr_per_seed", [])
    im = s[best].get("vs_imaml_per_seed", [])
    ok = sum(a > 0 and b > 0 for a, b in zip(dr, im, strict=False))
    rows.append(Claim("robot goals: IIDA reaches more than DR and iMAML", "Table II",
                      f"simulated arm, the best IIDA encoder ({_label(best)}): success "
                      f"{s[best]['success']:.1f}% against DR {s['dr']['success']:.1f}% and "
                      f"iMAML {s['imaml']['success']:.1f}%; higher than both on {ok} of "
                      f"{min(len(dr), len(im))} seeds", sign_verdict(ok, min(len(dr), len(im)))))
    d = s["dr"].get("vs_imaml_per_seed", [])
    rows.append(Claim("robot goals: DR reaches more than iMAML", "Table II",
                      f"simulated arm: DR {s['dr']['success']:.1f}% against iMAML "
                      f"{s['imaml']['success']:.1f}%; higher on {sum(x > 0 for x in d)} of "
                      f"{len(d)} seeds", sign_verdict(sum(x > 0 for x in d), len(d))))
    return rows


def latent_claims() -> list[Claim]:
    """More context helps; latents are self-consistent; they encode the parameters."""
    rows = []
    files = shipped_files("latent-*.json")
    if not files:
        return [Claim("more context points, lower error", "§III, Fig. 4", "no latent study",
                      "untested", "python -m iida_lite latent --task slide_puck --scale paper")]
    for path in files:
        res = load_study(path)
        task = res["config"]["task"] if "config" in res else path.stem.split("-")[1]
        s = summary(res)
        first = next(iter(res["seeds"].values()))
        sizes = list(first["sweep"]["sizes"])
        j0 = next(i for i, n in enumerate(sizes) if n > 0)
        fixed = [m for m in s["sweep"] if "(" not in m]
        pairs = [(m, k) for m in fixed for k in range(s["sweep"][m].shape[0])]
        ok = sum(s["sweep"][m][k, -1] < s["sweep"][m][k, j0] for m, k in pairs)
        rows.append(Claim(f"{_task(task)}: more context points, lower error", "§III, Fig. 4",
                          f"error at N = {sizes[-1]} below N = {sizes[j0]} for {ok} of "
                          f"{len(pairs)} (encoder, seed) pairs", sign_verdict(ok, len(pairs))))
        sc = first["self_consistency"]
        n_train = int(res.get("n_context", 8))
        if "random-init" in s["sc"] and n_train in sc["sizes"]:
            j = list(sc["sizes"]).index(n_train)
            floor = s["sc"]["random-init"][:, j]
            ok = sum(s["sc"][m][k, j] > max(sc["chance"], floor[k]) + 0.05
                     for m in fixed for k in range(s["sc"][m].shape[0]))
            n = sum(s["sc"][m].shape[0] for m in fixed)
            rows.append(Claim(f"{_task(task)}: latents of one environment are self-consistent",
                              "§V-C", f"self-consistency at N = {n_train} above chance and a "
                              f"random-init encoder (margin 0.05) for {ok} of {n} (encoder, "
                              "seed) pairs", sign_verdict(ok, n)))
        probe, fl = s["probe"], s["probe_floor"]
        pairs = [(m, k) for m in probe for k in range(next(iter(probe[m].values())).size)]
        ok = sum(any(probe[m][p][k] - fl[m][p][k] > 0.2 for p in probe[m]) for m, k in pairs)
        rows.append(Claim(f"{_task(task)}: latents cluster by environment (t-SNE)", "Fig. 5",
                          "proxy, a linear probe of the latent: at least one parameter decoded "
                          f"above its floor (R² margin 0.2) for {ok} of {len(pairs)} (encoder, "
                          "seed) pairs; the t-SNE picture itself is not scored",
                          sign_verdict(ok, len(pairs))))
    return rows


def claims() -> list[Claim]:
    """Every row of the ledger, from the shipped files."""
    shipped = shipped_results("table1-*.json")
    blocks = course_blocks(shipped)
    sac = course_blocks(shipped, policy_variant("sac"))  # the Humanoid on the SAC paths
    return (table1_claims(blocks) + table1_claims(sac, "sac") + many_seed_claims()
            + k_sweep_claims()
            + [average_reduction_claim(blocks), hopper_least_claim()]
            + table2_claims() + latent_claims())


def claims_block() -> str:
    """The ledger's generated table (markdown, between ``CLAIMS_BEGIN`` and ``CLAIMS_END``)."""
    rows = claims()
    counts = {v: sum(r.verdict == v for r in rows) for v in VERDICTS}
    lines = [CLAIMS_BEGIN, "",
             "Verdicts: " + ", ".join(f"{v} {counts[v]}" for v in VERDICTS) + ".", "",
             "| claim | paper | our evidence | verdict | to settle |", "|---|---|---|---|---|"]
    for r in rows:
        settle = f"`{r.settle}`" if r.settle else ""
        lines.append(f"| {r.claim} | {r.where} | {r.evidence} | **{r.verdict}** | {settle} |")
    return "\n".join(lines + ["", CLAIMS_END])


CLAIMS_BEGIN = ("<!-- BEGIN claims: generated by `python scripts/make_docs.py` from "
                "data/results/ -->")
CLAIMS_END = "<!-- END claims -->"
