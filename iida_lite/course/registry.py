"""The registry of exercise checks and the loader of the reference answers: the bottom of the
grading path, importing nothing else of the course (``integrity`` seals what it holds).

``register(name)`` makes a function ``fn(answer) -> verdict`` the check of exercise ``name``
(the check modules ``exercises_*`` register themselves on import); ``load_solutions()`` gives
``iida_lite.course.solutions`` on a teacher's install and None on a student copy.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable
from typing import Any

SOLUTIONS_MODULE = "iida_lite.course.solutions"
_CHECKS: dict[str, Callable[[Any], str]] = {}


def register(name: str) -> Callable[[Callable[[Any], str]], Callable[[Any], str]]:
    """Decorator: make ``fn(answer) -> verdict`` the check of exercise ``name``."""
    def deco(fn: Callable[[Any], str]) -> Callable[[Any], str]:
        _CHECKS[name] = fn
        return fn

    return deco


def load_solutions():
    """The reference answers (``iida_lite.course.solutions``) when this install has them (a
    teacher's), else None. Imported without writing bytecode, so that no
    ``__pycache__/solutions.*.pyc`` is left for a copy of the package to carry."""
    if SOLUTIONS_MODULE in sys.modules:
        return sys.modules[SOLUTIONS_MODULE]
    before = sys.dont_write_bytecode
    sys.dont_write_bytecode = True
    try:
        return importlib.import_module(SOLUTIONS_MODULE)
    except ImportError:
        return None
    finally:
        sys.dont_write_bytecode = before
