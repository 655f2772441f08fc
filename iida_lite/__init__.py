"""iida-lite: Implicit Identification for Dynamics Adaptation, as a course.

The package reads like the course; each room imports only the rooms before it:

* ``envs``        -- the simulated tasks: Slide Puck, Push Box and the Hopper, Swimmer and
  Humanoid body families, their parameter spaces (``envs.family``) and the task registry;
* ``data``        -- ribbon splits, context datasets, relabelling, behaviour policies;
* ``models``      -- f_theta, the encoders g_phi, IIDA, DR, explicit ID, iMAML, the registry;
* ``robot``       -- the robot contract, the simulated arm and the UR backend;
* ``train``       -- ``TrainConfig``, ``fit``, ``evaluate``, checkpoints, cached comparisons;
* ``analysis``    -- latent analyses, context-free floors, open-loop error (never trains);
* ``experiments`` -- scale tables, Table I, the latent and open-loop studies, results files;
* ``course``      -- notebook setup, exercise checks (and, separately, their solutions);
* ``io``, ``checks``, ``paths``, ``style`` -- small helpers every room may use.

The names a student types most are available here directly and load lazily, so that
``import iida_lite`` stays fast: ``notebook_setup``, ``get_task``, ``ContextDataset``,
``make_model``, ``TrainConfig``, ``fit``, ``evaluate``, and the notebooks' train-and-compare
call ``compare`` with its ``format_table``, and ``load_shipped`` (a shipped checkpoint found by
its settings, for load mode) with ``evaluation_seed``.
"""

from __future__ import annotations

import importlib
from typing import Any

from iida_lite.gl import configure_rendering

__version__ = "0.1.0"

# MuJoCo picks its OpenGL backend when first imported, and some room imports it at the top
# (the exercise checks, through ``iida_lite.course``, before ``notebook_setup`` runs): choose
# offscreen EGL here, before any of them, when no display is attached. A MUJOCO_GL that MuJoCo
# would refuse is refused where MuJoCo is needed (iida_lite.envs, iida_lite.robot), not here.
configure_rendering(check=False)

_LAZY: dict[str, str] = {
    "notebook_setup": "iida_lite.course.setup",
    "NotebookConfig": "iida_lite.course.setup",
    "get_task": "iida_lite.envs",
    "ContextDataset": "iida_lite.data.context",
    "make_model": "iida_lite.models.registry",
    "TrainConfig": "iida_lite.train.loop",
    "fit": "iida_lite.train.loop",
    "evaluate": "iida_lite.train.loop",
    "evaluation_seed": "iida_lite.train.loop",
    "compare": "iida_lite.train.cached",
    "format_table": "iida_lite.train.cached",
    "load_shipped": "iida_lite.train.cached",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'iida_lite' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])


__all__ = ["__version__", *_LAZY]
