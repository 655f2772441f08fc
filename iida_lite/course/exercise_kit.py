"""The tools every exercise check uses: the registry, fresh hidden seeds, comparisons, and the
guard that refuses the package's own implementation.

How a check decides, without the reference answers (a student copy ships without
``iida_lite.course.solutions``, so no check may call it):

* **Fresh, hidden inputs.** Every call draws its sizes and random inputs from a seed taken from
  the operating system (``secrets``), so no fixed seed can be read from this file and hard-coded.
* **Expected values computed another way.** A check never holds the answer as code the student
  could copy. It uses a property the answer must have (permutation invariance, a Galerkin
  condition, a fixed point), a construction whose answer is known by design (pairs of latents
  whose nearest neighbours are chosen by the check), a differently formulated computation (a
  numerical integral for a closed form, MuJoCo's batched ``rollout`` for a loop of ``mj_step``,
  pairwise differences for a variance), or statistics of many draws (a sampler's randomness).
* **The package's own implementation is refused.** ``refuse_package`` rejects an answer that is
  a package object, a subclass of one, or a ``functools.partial`` of one; ``guarded`` runs the
  answer under a profiler hook that notices any call into the package's implementation of the
  same thing (or a library shortcut named by the check), however it is wrapped.
* **Messages describe what is wrong, never the code that is right.**
"""

from __future__ import annotations

import functools
import inspect
import secrets
import sys
from collections.abc import Callable, Iterable
from contextlib import contextmanager
from typing import Any

import numpy as np
import torch

from iida_lite.course.grading import ExerciseError, submission_mode  # one error class
from iida_lite.course.registry import _CHECKS, SOLUTIONS_MODULE, load_solutions, register

__all__ = ["ExerciseError", "SOLUTIONS_MODULE", "_CHECKS", "as_array", "close", "fresh_rng",
           "fresh_seed", "guarded", "load_solutions", "refuse_package", "register", "scalar",
           "torch_gen"]

# ---------------------------------------------------------------------- hidden randomness
def fresh_seed() -> int:
    """A 63-bit seed from the operating system: different on every call, readable nowhere."""
    return secrets.randbits(63)


def fresh_rng() -> np.random.Generator:
    """A numpy generator seeded by ``fresh_seed``."""
    return np.random.default_rng(fresh_seed())


def torch_gen(rng: np.random.Generator) -> torch.Generator:
    """A torch generator seeded from ``rng`` (so one hidden seed drives a whole check)."""
    return torch.Generator().manual_seed(int(rng.integers(2**62)))


# ---------------------------------------------------------------------- comparisons
def as_array(x: Any) -> np.ndarray:
    """A numpy float64 copy of an array, tensor or number."""
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu()
    return np.asarray(x, dtype=float)


def close(got: Any, want: Any, what: str, rtol: float = 1e-4, atol: float = 1e-6) -> None:
    """Raise ``ExerciseError`` unless ``got`` has ``want``'s shape and values (to tolerance)."""
    try:
        got_a = as_array(got)
    except (TypeError, ValueError) as err:
        raise ExerciseError(f"{what}: expected numbers, got {type(got).__name__}") from err
    want_a = as_array(want)
    if got_a.shape != want_a.shape:
        raise ExerciseError(f"{what}: expected shape {want_a.shape}, got {got_a.shape}")
    if not np.all(np.isfinite(got_a)):
        raise ExerciseError(f"{what}: your result has NaN or inf entries")
    if not np.allclose(got_a, want_a, rtol=rtol, atol=atol):
        err = np.max(np.abs(got_a - want_a))
        raise ExerciseError(f"{what}: values are wrong (max abs error {err:.3g})")


def scalar(x: Any, what: str) -> float:
    """``x`` as one float, or ``ExerciseError`` saying a single number was expected."""
    arr = as_array(x) if not isinstance(x, int | float) else np.asarray(float(x))
    if arr.shape not in ((), (1,)):
        raise ExerciseError(f"{what}: return one number; got shape {arr.shape}")
    return float(arr.reshape(()))


# ---------------------------------------------------------------------- the package's own code


def _codes(obj: Any) -> list[Any]:
    """Code objects of a function, a method, or every function defined in a class."""
    if isinstance(obj, type):
        return [c for v in vars(obj).values() for c in _codes(v)]
    if isinstance(obj, staticmethod | classmethod):
        return _codes(obj.__func__)
    if isinstance(obj, property):
        return [c for f in (obj.fget, obj.fset) if f is not None for c in _codes(f)]
    fn = inspect.unwrap(obj) if callable(obj) else None
    code = getattr(fn, "__code__", None)
    return [code] if code is not None else []


def _is_package(obj: Any) -> bool:
    """True for an object of the package; the reference answers count too when a submission
    is graded (in self-study, the fallback checks them with these same checks)."""
    module = getattr(obj, "__module__", None) or ""
    return module.startswith("iida_lite.") and (module != SOLUTIONS_MODULE or submission_mode())


def refuse_package(answer: Any, forbidden: Iterable[Any], what: str) -> None:
    """Reject an answer that *is* the package's implementation (or a partial or subclass of it).

    Any object defined inside ``iida_lite`` (other than the reference answers) is refused too:
    the exercise asks for your own code.
    """
    forbidden = list(forbidden)
    target = answer
    while isinstance(target, functools.partial):
        target = target.func
    if any(target is f for f in forbidden) or _is_package(target) or (
            isinstance(target, type) and any(isinstance(f, type) and issubclass(target, f)
                                             for f in forbidden)):
        raise ExerciseError(f"{what}: that is the package's own implementation; write your own")


class _Tripwire:
    """Profiler hook noting the first call of a forbidden function during a ``with`` block."""

    def __init__(self, forbidden: Iterable[Any]) -> None:
        self.codes: dict[Any, str] = {}
        self.builtins: list[tuple[Any, str]] = []
        for obj in forbidden:
            name = getattr(obj, "__qualname__", None) or getattr(obj, "__name__", repr(obj))
            codes = _codes(obj)
            if codes:
                self.codes.update({c: name for c in codes})
            else:  # a C function (torch.linalg.solve, ...): seen as a "c_call" event
                self.builtins.append((obj, name))
        self.hit: str | None = None
        self.old: Any = None

    def _profile(self, frame: Any, event: str, arg: Any) -> None:
        if self.old is not None:  # a hook armed before this one (the reference wire) sees all
            self.old(frame, event, arg)
        if self.hit is not None:
            return
        if event == "call" and frame.f_code in self.codes:
            self.hit = self.codes[frame.f_code]
        elif event == "c_call":
            for fn, name in self.builtins:
                if arg is fn:
                    self.hit = name
                    return

    @contextmanager
    def armed(self):
        self.old = sys.getprofile()
        sys.setprofile(self._profile)
        try:
            yield self
        finally:
            sys.setprofile(self.old)


def guarded(fn: Callable[..., Any], *args: Any, forbidden: Iterable[Any] = (), what: str,
            **kwargs: Any) -> Any:
    """``fn(*args, **kwargs)``; ``ExerciseError`` if it called one of ``forbidden`` on the way
    (the package's own implementation of the exercise, or a library shortcut around it)."""
    wire = _Tripwire(forbidden)
    try:
        with wire.armed():
            out = fn(*args, **kwargs)
    except Exception as err:
        if wire.hit is None:
            raise
        raise _caught(what, wire.hit) from err
    if wire.hit is not None:
        raise _caught(what, wire.hit)
    return out


def _caught(what: str, name: str) -> ExerciseError:
    return ExerciseError(f"{what}: your answer calls {name}, which does the work the exercise "
                         "asks you to write; write it yourself")
