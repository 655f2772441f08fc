"""Tiny value checks shared by the configurations and constructors of every room."""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np


def is_int(v: Any) -> bool:
    """A Python or numpy integer, not a bool."""
    return isinstance(v, int | np.integer) and not isinstance(v, bool)


def is_num(v: Any) -> bool:
    """A finite Python or numpy number, not a bool."""
    return isinstance(v, int | float | np.number) and not isinstance(v, bool) and math.isfinite(v)


def widths(name: str, value: Any) -> tuple[int, ...]:
    """A non-empty sequence of positive ints (hidden layer widths) as a tuple; ``ValueError``
    naming ``name`` otherwise."""
    try:
        out = tuple(value)
    except TypeError:
        raise ValueError(f"{name} must be a sequence of positive ints; got {value!r}") from None
    if not out or not all(is_int(h) and h >= 1 for h in out):
        raise ValueError(f"{name} must be a non-empty sequence of positive ints; got {value!r}")
    return tuple(int(h) for h in out)


# ---------------------------------------------------------------------- argument checks
# One helper per kind of argument. Each raises before any work is done, with a message that names
# the argument, repeats the value it got and says what is allowed.

#: Seeds must lie in ``[0, SEED_LIMIT)``: numpy's ``default_rng``/``SeedSequence`` take any
#: non-negative int, but ``np.random.seed``, torch's ``manual_seed`` and MuJoCo's RNG stop at
#: 32 / 64 bits; 2**32 is the common range of all of them.
SEED_LIMIT = 2**32


class ArgumentError(ValueError, TypeError):
    """A bad argument value or type; both a ``ValueError`` and a ``TypeError``, so a caller that
    catches either (as the checks this package had before did) still catches it."""


class UnknownNameError(KeyError, ValueError):
    """A name that is not among the allowed ones; a ``KeyError`` (as a registry lookup raises)
    and a ``ValueError``."""

    def __str__(self) -> str:  # KeyError would print the message in quotes
        return str(self.args[0]) if self.args else ""


def seed(name: str, value: Any, limit: int = SEED_LIMIT) -> int:
    """``value`` as an int if it is a seed: a Python or numpy int (not a bool) in
    ``[0, limit)`` (default ``SEED_LIMIT`` = 2**32; a seed that only ever reaches torch's
    ``Generator.manual_seed`` may go up to 2**64). A float such as 2.7 is refused, never
    truncated.

    Raises ``ArgumentError`` naming ``name``."""
    if not is_int(value) or not 0 <= value < limit:
        bound = f"2**{limit.bit_length() - 1}" if limit & (limit - 1) == 0 else str(limit)
        raise ArgumentError(f"{name} must be an int in [0, {bound}) (a seed; not a bool or a "
                            f"float); got {value!r}")
    return int(value)


def seeds(name: str, value: Any) -> tuple[int, ...]:
    """A non-empty sequence of seeds (``seed``) as a tuple of ints; a bare int or string is
    refused (``seeds=0`` is not ``(0,)``). Raises ``ArgumentError`` naming ``name``."""
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
        raise ArgumentError(f"{name} must be a non-empty sequence of int seeds in [0, 2**32) "
                            f"such as (0, 1, 2), not a bare {type(value).__name__}; got "
                            f"{value!r}")
    out = tuple(value)
    if not out:
        raise ArgumentError(f"{name} must be a non-empty sequence of int seeds; got {value!r}")
    return tuple(seed(f"{name}[{i}]", v) for i, v in enumerate(out))


def count(name: str, value: Any, optional: bool = False) -> int | None:
    """``value`` as an int if it is a count: a positive Python or numpy int (not a bool; 1.9
    is refused, never truncated to 1); ``None`` passes when ``optional``.

    Raises ``ArgumentError`` (a ``ValueError``) naming ``name``."""
    if value is None and optional:
        return None
    if not is_int(value) or value < 1:
        raise ArgumentError(f"{name} must be a positive int" + (" or None" if optional else "")
                            + f"; got {value!r}")
    return int(value)


#: The name the model code uses for ``count`` (one check, two names).
positive_int = count


def number(name: str, value: Any, low: float | None = None, high: float | None = None) -> float:
    """``value`` as a float if it is a finite Python or numpy number (not a bool) in
    ``[low, high]`` (either bound may be None: unbounded). Raises ``ArgumentError`` naming
    ``name`` and the allowed range."""
    ok = is_num(value) and (low is None or value >= low) and (high is None or value <= high)
    if not ok:
        lo = "-inf" if low is None else f"{low:g}"
        hi = "inf" if high is None else f"{high:g}"
        raise ArgumentError(f"{name} must be a finite number in [{lo}, {hi}]; got {value!r}")
    return float(value)


def fraction(name: str, value: Any) -> float:
    """``value`` as a float if it is a probability or fraction: a finite number in ``[0, 1]``.
    Raises ``ArgumentError`` naming ``name``."""
    return number(name, value, 0.0, 1.0)


def _as_path(name: str, value: Any) -> Path:
    if not isinstance(value, str | os.PathLike) or not str(value):
        raise ArgumentError(f"{name} must be a path (a non-empty str or os.PathLike); got "
                            f"{value!r}")
    return Path(value)


def _place(name: str, value: Any, kind: str, must_exist: bool) -> Path:
    """``value`` as a ``Path`` that can be a ``kind`` (``"folder"`` or ``"file"``): an existing
    one, or (unless ``must_exist``) a path not yet there whose nearest existing parent is a
    folder. The other kind is refused. Nothing is created."""
    path = _as_path(name, value)
    if path.exists():
        if path.is_dir() != (kind == "folder"):
            other = "a folder" if path.is_dir() else "an existing file"
            raise ArgumentError(f"{name} must be a {kind}; {str(path)!r} is {other}")
        return path
    if must_exist:
        raise ArgumentError(f"{name} must be an existing {kind}; {str(path)!r} does not exist")
    parent = next((p for p in path.parents if p.exists()), None)
    if parent is not None and not parent.is_dir():
        raise ArgumentError(f"{name} must be a {kind} path; {str(path)!r} lies under "
                            f"{str(parent)!r}, which is a file")
    return path


def folder(name: str, value: Any, must_exist: bool = False) -> Path:
    """``value`` as a ``Path`` if it can be a folder: an existing folder, or (unless
    ``must_exist``) a path not yet there whose nearest existing parent is a folder, so that
    ``mkdir(parents=True)`` can make it. An existing *file* is refused (``mkdir`` would only
    say "[Errno 17] File exists"). Nothing is created. Raises ``ArgumentError`` naming
    ``name``."""
    return _place(name, value, "folder", must_exist)


def file(name: str, value: Any, must_exist: bool = False) -> Path:
    """``value`` as a ``Path`` if it can be a file: an existing file, or (unless
    ``must_exist``) a path not yet there whose nearest existing parent is a folder. An
    existing *folder* is refused. Nothing is created. Raises ``ArgumentError`` naming
    ``name``."""
    return _place(name, value, "file", must_exist)


def choice(name: str, value: Any, allowed: Iterable[str]) -> str:
    """``value`` if it is one of the names ``allowed``. A value that is not a string (a list
    such as ``["slide_puck"]``, say) raises ``ArgumentError``; an unknown name raises
    ``UnknownNameError`` (a ``KeyError``); both name ``name`` and list the allowed names."""
    allowed = list(allowed)
    if not isinstance(value, str):
        raise ArgumentError(f"{name} must be one name (a str) of {allowed}; got {value!r}")
    if value not in allowed:
        raise UnknownNameError(f"unknown {name} {value!r}; allowed: {allowed}")
    return value


def names(name: str, value: Any, allowed: Iterable[str]) -> tuple[str, ...]:
    """A non-empty sequence of names, each one of ``allowed``, as a tuple (order kept). A bare
    string is refused (``"dr"`` is not ``("d", "r")``), as are an empty sequence and a
    non-string item (``ArgumentError``); unknown names raise ``UnknownNameError`` (a
    ``KeyError``) listing them and the allowed names."""
    allowed = list(allowed)
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
        hint = f" (one name: ({value!r},))" if isinstance(value, str) else ""
        raise ArgumentError(f"{name} must be a sequence of names of {allowed}, not a bare "
                            f"{type(value).__name__}{hint}; got {value!r}")
    out = tuple(value)
    if not out:
        raise ArgumentError(f"{name} must name at least one of {allowed}; got {value!r}")
    bad = [v for v in out if not isinstance(v, str)]
    if bad:
        raise ArgumentError(f"{name} must hold names (str) of {allowed}; got {bad}")
    unknown = [v for v in out if v not in allowed]
    if unknown:
        raise UnknownNameError(f"unknown {name} {unknown}; allowed: {allowed}")
    return out


def float_array(name: str, value: Any) -> np.ndarray:
    """``value`` as a float64 ``np.ndarray`` (any shape), or ``ArgumentError`` naming ``name``
    when it is not an array of numbers (a string, a ragged list, ``None``...). Shapes and
    ranges are the caller's to check."""
    if isinstance(value, str | bytes) or value is None:
        raise ArgumentError(f"{name} must be an array of numbers; got {value!r}")
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ArgumentError(f"{name} must be an array of numbers; got {short_repr(value)} "
                            f"({exc})") from None


def short_repr(value: Any, limit: int = 80) -> str:
    """``repr(value)`` cut to ``limit`` characters (and "..."), for error messages."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "..."
