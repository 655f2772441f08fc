"""Every chapter in load mode, the reader's default, as a new reader first runs it (chapters
00-05 here, 06-10 in ``test_load_mode_late.py``, so that the two pytest workers share them).

nbmake runs the notebooks in smoke mode (tiny models trained on the spot: the training paths).
These tests run each of them once more in **load** mode with ``IIDA_CHECKPOINTS_STRICT=1`` on
a cache that is empty when the file starts (its chapters then share it, as one reader's
chapters do): every model a chapter shows must come from ``data/checkpoints/`` (found by its
recipe and checked against its recorded evaluation MSE), so a stale checkpoint, an edited
manifest number or a simulator that differs in substance fails here instead of in a reader's
first hour. Each chapter must also finish within ``LOAD_BUDGET_S`` (timed while the other
worker runs other tests): a chapter that simulates Push Box's paper-scale training set, or
trains, does not. ``benchmarks/bench_load_mode.py`` times each chapter alone on its own empty
cache.
"""

from __future__ import annotations

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((REPO / "notebooks").glob("[0-9][0-9]_*.ipynb"))
EARLY = [p for p in NOTEBOOKS if p.name[:2] <= "05"]
#: The most one chapter may take in load mode (the issue's bound on an idle 2-core machine).
LOAD_BUDGET_S = 300


@pytest.fixture(scope="module")
def load_env(tmp_path_factory):
    """The environment of a reader's first run: load mode, strict, fresh cache and results."""
    from iida_lite.course.checkpoints import first_run_env

    return first_run_env(tmp_path_factory.mktemp("load-mode"))


def run_in_load_mode(path: Path, env: dict[str, str]) -> float:
    """Execute one chapter in ``env``; its wall seconds, within ``LOAD_BUDGET_S``. A cell that
    raises fails the test with its traceback."""
    from iida_lite.course.checkpoints import run_notebook

    seconds = run_notebook(path, LOAD_BUDGET_S, env)
    assert seconds <= LOAD_BUDGET_S, f"{path.name} took {seconds:.0f} s in load mode"
    return seconds


def test_every_chapter_is_run_by_one_of_the_two_files():
    from tests.test_load_mode_late import LATE

    assert sorted(EARLY + LATE) == NOTEBOOKS and not set(EARLY) & set(LATE)
    assert len(NOTEBOOKS) == 11, [p.name for p in NOTEBOOKS]


@pytest.mark.parametrize("path", EARLY, ids=lambda p: p.stem)
def test_the_chapter_runs_in_load_mode_from_shipped_checkpoints(path, load_env):
    run_in_load_mode(path, load_env)
