"""The environment of the notebook kernels and grader processes that tests start: smoke mode,
a headless matplotlib backend, one thread per process (the tests already run two at a time),
this checkout first on the import path, and offscreen MuJoCo rendering without a display."""

from __future__ import annotations

import os
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def kernel_env() -> dict[str, str]:
    """A copy of ``os.environ`` for a child process that runs course notebooks."""
    env = dict(os.environ, IIDA_SMOKE="1", MPLBACKEND="Agg", OMP_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(
        os.pathsep)
    if not env.get("DISPLAY"):
        env.setdefault("MUJOCO_GL", "egl")
    return env
