"""Automatic checks for the notebooks' "Your turn" exercises.

Every exercise cell defines a function (or value) for the student to write, then calls
``check(name, answer)``. The check compares the answer with a reference on fresh random inputs and
prints a one-line verdict. A wrong answer raises ``ExerciseError`` with a hint, so teachers can
grade a notebook by running it. An answer left as ``None`` (not attempted yet) is reported as such
and the reference solution is checked instead, so an untouched notebook still runs end to end.

Reference solutions live in ``iida_lite.solutions``; teachers may delete that module from the
student copy.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch


class ExerciseError(AssertionError):
    """The answer of an exercise is wrong; the message says how."""


_CHECKS: dict[str, Callable[[Any], str]] = {}


def register(name: str) -> Callable[[Callable[[Any], str]], Callable[[Any], str]]:
    def deco(fn: Callable[[Any], str]) -> Callable[[Any], str]:
        _CHECKS[name] = fn
        return fn

    return deco


def check(name: str, answer: Any) -> bool:
    """Check the answer of exercise ``name``; return True when it was the student's own answer.

    Raises ``KeyError`` for an unknown exercise and ``ExerciseError`` for a wrong answer.
    """
    if name not in _CHECKS:
        raise KeyError(f"unknown exercise {name!r}; known: {sorted(_CHECKS)}")
    if answer is None:
        from iida_lite import solutions

        _CHECKS[name](getattr(solutions, name.replace("-", "_")))
        print(f"Exercise '{name}': not attempted yet (answer is None). The reference solution "
              "passes the check; now write your own.")
        return False
    verdict = _CHECKS[name](answer)
    print(f"Exercise '{name}': correct. {verdict}")
    return True


def _close(got: Any, want: Any, what: str, rtol: float = 1e-4, atol: float = 1e-6) -> None:
    got_a = np.asarray(got.detach() if isinstance(got, torch.Tensor) else got, dtype=float)
    want_a = np.asarray(want.detach() if isinstance(want, torch.Tensor) else want, dtype=float)
    if got_a.shape != want_a.shape:
        raise ExerciseError(f"{what}: expected shape {want_a.shape}, got {got_a.shape}")
    if not np.allclose(got_a, want_a, rtol=rtol, atol=atol):
        err = np.max(np.abs(got_a - want_a))
        raise ExerciseError(f"{what}: values differ from the reference (max abs error {err:.3g})")


@register("slide-distance")
def _check_slide_distance(fn: Callable[[float, float], float]) -> str:
    g = 9.81
    for v, mu in [(0.3, 0.05), (0.2, 0.02), (0.4, 0.1)]:
        _close(fn(v, mu), v**2 / (2 * mu * g), f"slide_distance({v}, {mu})", rtol=1e-3)
    return "Coulomb friction stops a puck after v^2 / (2 mu g)."
