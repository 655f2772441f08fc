"""Environment families: the hidden factors ``e ~ P_E`` of an MDP family ``M(e)``.

A family is described by a ``ParameterSpace``: an ordered tuple of named, bounded parameters that
carry units. Parameter *vectors* are numpy arrays of shape ``(dim,)`` or ``(n, dim)`` in the
parameters' physical units, in the order of ``ParameterSpace.names``.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from iida_lite.checks import UnknownNameError, float_array


@dataclass(frozen=True)
class Parameter:
    """One varied environment factor.

    Attributes:
        name: identifier, e.g. ``"puck_mass"``.
        low, high: closed range of allowed values, in ``unit``.
        unit: physical unit, e.g. ``"kg"``, ``"deg"``, ``"m/s"`` (``"-"`` for dimensionless).
        doc: one sentence on how the simulator applies it.
        default: nominal value (inside the range).
    """

    name: str
    low: float
    high: float
    unit: str
    doc: str = ""
    default: float | None = None

    def __post_init__(self) -> None:
        if not (np.isfinite(self.low) and np.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"parameter {self.name!r}: need finite low < high, got "
                             f"[{self.low}, {self.high}]")
        if self.default is not None and not self.low <= self.default <= self.high:
            raise ValueError(f"parameter {self.name!r}: default {self.default} outside "
                             f"[{self.low}, {self.high}]")

    @property
    def nominal(self) -> float:
        """The default, or the middle of the range when none is given."""
        return self.default if self.default is not None else 0.5 * (self.low + self.high)


@dataclass(frozen=True)
class ParameterSpace:
    """An ordered set of ``Parameter``s: the support of ``P_E``."""

    params: tuple[Parameter, ...]

    def __post_init__(self) -> None:
        names = [p.name for p in self.params]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate parameter names in {names}")

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    @property
    def dim(self) -> int:
        return len(self.params)

    @property
    def low(self) -> np.ndarray:
        """Lower bounds, shape ``(dim,)``."""
        return np.array([p.low for p in self.params], dtype=np.float64)

    @property
    def high(self) -> np.ndarray:
        """Upper bounds, shape ``(dim,)``."""
        return np.array([p.high for p in self.params], dtype=np.float64)

    @property
    def units(self) -> tuple[str, ...]:
        return tuple(p.unit for p in self.params)

    def digest(self) -> str:
        """SHA-256 (16 hex digits) of every parameter's name, unit, range and nominal value:
        part of every dataset recipe, so a changed range is never taken for the old one."""
        blob = json.dumps([[p.name, p.unit, float(p.low), float(p.high), float(p.nominal)]
                           for p in self.params])
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def nominal(self) -> np.ndarray:
        """Nominal parameter vector, shape ``(dim,)``."""
        return np.array([p.nominal for p in self.params], dtype=np.float64)

    def index(self, name: str) -> int:
        """Position of a parameter; raises ``KeyError`` listing the allowed names."""
        try:
            return self.names.index(name)
        except ValueError:
            raise UnknownNameError(f"unknown parameter {name!r}; allowed: "
                                   f"{list(self.names)}") from None

    def validate(self, values: np.ndarray | Sequence[float]) -> np.ndarray:
        """Check shape, finiteness and range; return a float64 array ``(n, dim)`` (or ``(dim,)``).

        Raises ``ValueError`` naming the offending parameter and its allowed range.
        """
        arr = float_array("parameter vectors", values)
        if arr.ndim not in (1, 2) or arr.shape[-1] != self.dim:
            raise ValueError(f"parameter vectors must have shape (dim,) or (n, dim) with dim="
                             f"{self.dim} ({list(self.names)}); got shape {arr.shape}")
        flat = arr.reshape(-1, self.dim)
        if not np.all(np.isfinite(flat)):
            bad = [self.names[j] for j in range(self.dim) if not np.all(np.isfinite(flat[:, j]))]
            raise ValueError(f"parameter values must be finite; NaN or inf in {bad}")
        tol = 1e-9 * (self.high - self.low)
        for j, p in enumerate(self.params):
            col = flat[:, j]
            if np.any(col < p.low - tol[j]) or np.any(col > p.high + tol[j]):
                raise ValueError(f"parameter {p.name!r} must lie in [{p.low}, {p.high}] {p.unit}; "
                                 f"got values in [{col.min():.6g}, {col.max():.6g}]")
        return arr

    def from_dict(self, values: Mapping[str, float]) -> np.ndarray:
        """Vector from a ``{name: value}`` mapping; missing names take their nominal value."""
        unknown = set(values) - set(self.names)
        if unknown:
            raise UnknownNameError(f"unknown parameter(s) {sorted(unknown)}; allowed: "
                                   f"{list(self.names)}")
        vec = np.array([values.get(p.name, p.nominal) for p in self.params], dtype=np.float64)
        return self.validate(vec)

    def to_dict(self, vector: np.ndarray) -> dict[str, float]:
        """``{name: value}`` of one parameter vector of shape ``(dim,)``."""
        vec = self.validate(vector)
        if vec.ndim != 1:
            raise ValueError(f"to_dict takes one vector of shape ({self.dim},); got {vec.shape}")
        return {n: float(v) for n, v in zip(self.names, vec, strict=True)}

    def to_unit(self, values: np.ndarray) -> np.ndarray:
        """Scale parameter vectors to ``[0, 1]`` by range (the Explicit-ID input)."""
        return (np.asarray(values, dtype=np.float64) - self.low) / (self.high - self.low)

    def from_unit(self, unit_values: np.ndarray) -> np.ndarray:
        """Inverse of ``to_unit``."""
        return self.low + np.asarray(unit_values, dtype=np.float64) * (self.high - self.low)

    def sample_uniform(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` vectors drawn uniformly over the whole box, shape ``(n, dim)``."""
        return self.from_unit(rng.random((n, self.dim)))

    def describe(self) -> str:
        """A small text table of the parameters (name, range, unit, doc)."""
        rows = [f"{'parameter':<18}{'low':>9}{'high':>9}  unit    how it acts"]
        for p in self.params:
            rows.append(f"{p.name:<18}{p.low:>9.4g}{p.high:>9.4g}  {p.unit:<7} {p.doc}")
        return "\n".join(rows)
