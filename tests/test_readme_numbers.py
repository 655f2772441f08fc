"""Every number of the results page (docs/results.md) and of the README's headline comes from
a shipped file (or is the paper's, or a setting), and editing one by hand -- in either page or
in a file -- fails."""

import json
import shutil

import pytest

import iida_lite.experiments.report as readme
import iida_lite.experiments.results as results_mod
from iida_lite.envs.slide_puck import SLIDE_PUCK_SPACE
from iida_lite.experiments import scales
from iida_lite.experiments.report import (
    BEGIN,
    END,
    HEADLINE_BEGIN,
    HEADLINE_END,
    headline_block,
    results_block,
)
from iida_lite.experiments.results import load_results
from iida_lite.paths import DATA_DIR
from scripts.make_docs import (
    CLAIMS_PAGE,
    README,
    RESULTS_PAGE,
    numbers_in,
    replace_block,
    results_section,
    unbacked_numbers,
)


def settings() -> set[str]:
    """Numbers the prose may state because they are settings, read from the code: training
    lengths, context sizes, iMAML's reduced budget, network widths, the wind range, and small
    counts (seeds, "k of n")."""
    out = {str(n) for n in range(11)}
    for (scale, _), spec in scales.SCALE_TABLE.items():
        if scale == "smoke":
            continue
        out |= {str(spec.train["steps"]), str(spec.train["lr_decay_step"]), str(spec.n_context)}
        for m in spec.methods.values():
            out |= {str(v) for k, v in m.train.items() if k in ("steps", "batch_size")}
            out |= {str(w) for w in m.model.get("hidden", ())}
    out |= {"256", "512", "5000"}  # DR's and the paper's iMAML widths; the iMAML run to do
    out |= {f"{SLIDE_PUCK_SPACE.high[SLIDE_PUCK_SPACE.names.index('wind_x')]:g}"}
    out |= {"64000", "40000", "20000", "10000", "2000", "1000"}  # also written with spaces
    return out


def test_the_results_page_holds_exactly_the_block_generated_from_the_shipped_files():
    text = RESULTS_PAGE.read_text()
    i, j = text.find(BEGIN), text.find(END)
    assert 0 <= i < j, "docs/results.md lacks the generated results block"
    assert text[i:j + len(END)] == results_block(), (
        "docs/results.md's block differs from data/results/: run `python scripts/make_docs.py`")


def test_the_claims_ledger_holds_exactly_the_generated_table():
    from iida_lite.experiments.claims import (
        CLAIMS_BEGIN,
        CLAIMS_END,
        VERDICTS,
        claims,
        claims_block,
    )

    text = CLAIMS_PAGE.read_text()
    i, j = text.find(CLAIMS_BEGIN), text.find(CLAIMS_END)
    assert 0 <= i < j, "docs/claims.md lacks the generated claims table"
    assert text[i:j + len(CLAIMS_END)] == claims_block(), (
        "docs/claims.md differs from data/results/: run `python scripts/make_docs.py`")
    rows = claims()
    assert {r.verdict for r in rows} <= set(VERDICTS)
    for needed in ("63%", "explicit ID", "Hopper", "Table II", "self-consistent", "t-SNE",
                   "more context"):
        assert any(needed in r.claim or needed in r.where for r in rows), needed
    assert all(r.settle for r in rows if r.verdict == "untested")
    assert "(docs/claims.md)" in README.read_text()


def test_claim_verdicts_follow_the_per_seed_signs():
    from iida_lite.experiments.claims import interval_verdict, sign_verdict

    assert sign_verdict(3, 3) == "reproduced" and sign_verdict(0, 3) == "contradicted"
    assert sign_verdict(2, 3) == "partly" and sign_verdict(0, 0) == "untested"
    assert interval_verdict(0.5, 0.7, 0.63) == "reproduced"
    assert interval_verdict(0.06, 0.26, 0.63) == "partly"
    assert interval_verdict(-0.3, -0.1, 0.63) == "contradicted"


def test_the_readme_holds_exactly_the_generated_headline():
    text = README.read_text()
    i, j = text.find(HEADLINE_BEGIN), text.find(HEADLINE_END)
    assert 0 <= i < j, "the README lacks the generated headline"
    assert text[i:j + len(HEADLINE_END)] == headline_block(), (
        "the README's headline differs from data/results/: run `python scripts/make_docs.py`")
    head = headline_block()
    assert any("." in n for n in numbers_in(head)), "the headline shows no measured number"
    assert len(head.strip().splitlines()) == 2 + 2 + 3  # markers, blank lines, three lines


def test_every_number_of_the_results_prose_is_backed():
    assert unbacked_numbers(RESULTS_PAGE.read_text(), settings()) == []


def test_a_number_edited_by_hand_in_the_results_page_fails():
    text = RESULTS_PAGE.read_text()
    block = results_block()
    nums = [n for n in numbers_in(block) if "." in n]
    assert nums, "the generated block shows no measured number"
    first = nums[0]
    edited = replace_block(text, block.replace(first, f"{float(first) + 0.01:.2f}", 1))
    i, j = edited.find(BEGIN), edited.find(END)
    assert edited[i:j + len(END)] != results_block()  # the block test catches it
    prose = edited.replace("**How to read it.**", "**How to read it.** (DR 12.34 here)")
    assert "12.34" in unbacked_numbers(prose, settings())  # the prose test catches it
    with pytest.raises(ValueError, match="markers"):
        replace_block("no markers here", block)
    assert results_section(text).startswith("## Results so far")


def test_a_shipped_number_edited_by_hand_changes_the_generated_block(tmp_path, monkeypatch):
    copy = tmp_path / "data"
    shutil.copytree(DATA_DIR / "results", copy / "results")
    path = copy / "results" / "table1-hopper-cpu.json"
    res = json.loads(path.read_text())
    res["runs"][0]["test_mse"] *= 1.5
    path.write_text(json.dumps(res))
    before = results_block()
    monkeypatch.setattr(results_mod, "DATA_DIR", copy)
    monkeypatch.setattr(readme, "DATA_DIR", copy)
    assert results_block() != before


SLIDE = DATA_DIR / "results" / "table1-slide_puck-cpu.json"
OLD = DATA_DIR / "results" / "table1-slide_puck-paper.json"


@pytest.mark.skipif(not (SLIDE.exists() and OLD.exists()), reason="no Slide Puck files")
def test_runs_the_at_rest_rule_cannot_change_reproduce_the_old_rule_bit_for_bit():
    """The justification of ``--reuse``: on a seed whose validation and test slides all stop,
    a run trained again under the at-rest rule gives exactly the old file's test MSE."""
    new, old = load_results(SLIDE), load_results(OLD)
    old_runs = {(r["method"], r["seed"]): r for r in old["runs"]}
    checked = 0
    for r in new["runs"]:
        status = new["data"][str(r["seed"])]["status"]
        all_rest = all(sum(status[s].values()) == status[s]["ok"] for s in ("val", "test"))
        if "reused_from" in r["metrics"] or not all_rest or (r["method"], r["seed"]) not in (
                old_runs):
            continue
        assert r["test_mse"] == old_runs[(r["method"], r["seed"])]["test_mse"]
        checked += 1
    assert checked >= 3  # DR, explicit ID and IIDA average were trained again on seed 0
    reused = [r for r in new["runs"] if "reused_from" in r["metrics"]]
    for r in reused:
        status = new["data"][str(r["seed"])]["status"]
        assert all(sum(status[s].values()) == status[s]["ok"] for s in ("val", "test"))
        assert r["metrics"]["test_mse_at_rest"] == r["test_mse"]


def test_the_vertical_feet_mark_follows_the_files_made_before_note():
    """‡ marks a Humanoid block only when one of its files says it predates the horizontal
    feet; the shipped Humanoid files were rerun with them, so no shipped row carries it."""
    stale = {"sources": [{"made_before": [readme.VERTICAL_FEET + " (issue 14): made with the "
                                                                 "original code's offset"]}]}
    fresh = {"sources": [{"made_before": ["at-rest model selection (issue 14): ..."]}]}
    assert readme.vertical_feet(stale) and not readme.vertical_feet(fresh)
    assert not readme.vertical_feet({"sources": [{"made_before": []}]})
    old = json.loads((DATA_DIR / "results" / "table1-humanoid-cpu.json").read_text())
    assert not any(n.startswith(readme.VERTICAL_FEET) for n in old.get("made_before", []))
    assert "‡" not in "\n".join(readme.table_rows())
