"""Every chapter in load mode, the reader's default, as a new reader first runs it.

nbmake runs the notebooks in smoke mode (tiny models trained on the spot: the training paths).
This file runs each of them once more in **load** mode with ``IIDA_CHECKPOINTS_STRICT=1`` on a
cache that is empty when the session starts: every model a chapter shows must come from
``data/checkpoints/`` (found by its recipe and checked against its recorded evaluation MSE), and
a stale checkpoint, an edited manifest number or a simulator that differs in substance fails
here instead of in a reader's first hour. Each chapter must also finish within
``LOAD_BUDGET_S``: a chapter that trains, or simulates a paper-scale training set just to show
a shipped model, does not.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((REPO / "notebooks").glob("[0-9][0-9]_*.ipynb"))
#: The most one chapter may take in load mode on an empty cache (the issue's bound on an idle
#: 2-core machine; under pytest the other worker shares the cores).
LOAD_BUDGET_S = 300


@pytest.fixture(scope="module")
def load_env(tmp_path_factory):
    """The environment of a reader's first run: load mode, strict, fresh cache and results."""
    root = tmp_path_factory.mktemp("load-mode")
    env = {k: v for k, v in os.environ.items()
           if k not in ("IIDA_SMOKE", "IIDA_MODE", "IIDA_CHECKPOINTS", "IIDA_CHECKPOINTS_BUILD")}
    env.update({"IIDA_MODE": "load", "IIDA_CHECKPOINTS_STRICT": "1",
                "IIDA_CACHE": str(root / "cache"), "IIDA_RESULTS": str(root / "results")})
    return env


def test_every_chapter_is_here():
    assert len(NOTEBOOKS) == 11, [p.name for p in NOTEBOOKS]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_the_chapter_runs_in_load_mode_from_shipped_checkpoints(path, load_env):
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(nb, timeout=LOAD_BUDGET_S, kernel_name="python3",
                            resources={"metadata": {"path": str(path.parent)}})
    start = time.perf_counter()
    client.execute(env=load_env)  # a cell that raises fails the test with its traceback
    seconds = time.perf_counter() - start
    printed = "".join(out.get("text", "") for cell in nb.cells if cell.cell_type == "code"
                      for out in cell.get("outputs", []) if out.get("output_type") == "stream")
    assert "load mode: no shipped checkpoint" not in printed
    assert seconds <= LOAD_BUDGET_S, f"{path.name} took {seconds:.0f} s in load mode"
