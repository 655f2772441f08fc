"""Chapters 06-10 in load mode, strict, on a cache that starts empty (``test_load_mode.py``
says why, and runs 00-05)."""

from __future__ import annotations

import pytest

from tests.test_load_mode import NOTEBOOKS, load_env, run_in_load_mode  # noqa: F401 - fixture

LATE = [p for p in NOTEBOOKS if p.name[:2] > "05"]


@pytest.mark.parametrize("path", LATE, ids=lambda p: p.stem)
def test_the_chapter_runs_in_load_mode_from_shipped_checkpoints(path, load_env):  # noqa: F811
    run_in_load_mode(path, load_env)
