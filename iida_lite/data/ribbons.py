"""Parameter stripes ("ribbons"): the paper's out-of-distribution train/val/test split.

Each parameter range is cut into ``n_ribbons`` (30) equal stripes. The stripes of every parameter
are shuffled with a seeded generator and dealt out: 80% to train, the rest split evenly between
validation and test. An environment of a split draws *every* coordinate from a stripe of that split,
so validation and test environments are never inside a training stripe of any parameter.

Reproducible across processes and machines: the shuffle uses ``numpy.random.SeedSequence``
(no salted ``hash``), keyed by the seed and the parameter's position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from iida_lite.envs.family import ParameterSpace

SPLITS: tuple[str, ...] = ("train", "val", "test")


@dataclass(frozen=True)
class RibbonSplit:
    """Which stripe of which parameter belongs to which split.

    Attributes:
        space: the parameter space that was split.
        n_ribbons: stripes per parameter.
        assignment: int array ``(dim, n_ribbons)``; entry ``[j, r]`` is the split index
            (0 train, 1 val, 2 test) of stripe ``r`` of parameter ``j``.
        seed: the seed of the shuffle (``None`` for the contiguous variant).
    """

    space: ParameterSpace
    n_ribbons: int
    assignment: np.ndarray
    seed: int | None

    def ribbons(self, split: str) -> list[np.ndarray]:
        """Per parameter, the sorted stripe indices of ``split``."""
        k = split_index(split)
        return [np.flatnonzero(row == k) for row in self.assignment]

    def edges(self) -> np.ndarray:
        """Stripe edges in physical units, shape ``(dim, n_ribbons + 1)``."""
        lo, hi = self.space.low, self.space.high
        t = np.linspace(0.0, 1.0, self.n_ribbons + 1)
        return lo[:, None] + t[None, :] * (hi - lo)[:, None]

    def ribbon_of(self, values: np.ndarray) -> np.ndarray:
        """Stripe index of every coordinate of ``values`` ``(n, dim)``; same shape, int."""
        u = self.space.to_unit(self.space.validate(values))
        return np.clip((u * self.n_ribbons).astype(np.int64), 0, self.n_ribbons - 1)

    def split_of(self, values: np.ndarray) -> np.ndarray:
        """Split index (0/1/2) of every coordinate of ``values`` ``(n, dim)``."""
        idx = self.ribbon_of(values)
        idx2 = np.atleast_2d(idx)
        out = self.assignment[np.arange(self.space.dim)[None, :], idx2]
        return out.reshape(idx.shape)

    def sample(self, split: str, n: int, rng: np.random.Generator | int) -> np.ndarray:
        """Draw ``n`` parameter vectors of ``split``, shape ``(n, dim)``, in physical units.

        Per parameter: pick one of the split's stripes uniformly, then a value uniformly inside it.
        """
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        rng = np.random.default_rng(rng)
        allowed = self.ribbons(split)
        dim = self.space.dim
        u = np.empty((n, dim))
        for j in range(dim):  # dim is small (<= 8); the n draws are vectorised
            stripe = rng.choice(allowed[j], size=n)
            u[:, j] = (stripe + rng.random(n)) / self.n_ribbons
        return self.space.from_unit(u)


def split_index(split: str) -> int:
    """0, 1 or 2 for ``"train"``, ``"val"``, ``"test"``; raises ``ValueError`` otherwise."""
    try:
        return SPLITS.index(split)
    except ValueError:
        raise ValueError(f"unknown split {split!r}; allowed: {list(SPLITS)}") from None


def split_counts(n_ribbons: int, train_fraction: float) -> tuple[int, int, int]:
    """Stripes per split: ``round(train_fraction * n)`` to train, the rest halved (val gets the
    smaller half when it is odd)."""
    if n_ribbons < 3:
        raise ValueError(f"need at least 3 ribbons (one per split), got {n_ribbons}")
    if not 0.0 < train_fraction < 1.0:
        raise ValueError(f"train_fraction must be in (0, 1), got {train_fraction}")
    n_train = min(max(int(round(train_fraction * n_ribbons)), 1), n_ribbons - 2)
    rest = n_ribbons - n_train
    n_val = rest // 2
    return n_train, n_val, rest - n_val


def make_ribbon_split(
    space: ParameterSpace,
    seed: int | None = 0,
    n_ribbons: int = 30,
    train_fraction: float = 0.8,
    contiguous: bool = False,
) -> RibbonSplit:
    """Cut every parameter range into ``n_ribbons`` stripes and deal them to train/val/test.

    Args:
        space: the family's parameter space.
        seed: integer seed of the shuffle; each parameter gets its own child seed.
        n_ribbons: stripes per parameter (paper: 30).
        train_fraction: share of stripes for training (paper: 0.8); the rest is halved.
        contiguous: the original code's variant: no shuffle, validation takes the stripes just
            below the top and test the top ones (joint upward extrapolation).

    Returns:
        A ``RibbonSplit`` whose ``assignment`` has shape ``(dim, n_ribbons)``.
    """
    n_train, n_val, n_test = split_counts(n_ribbons, train_fraction)
    labels = np.repeat(np.arange(3), [n_train, n_val, n_test])
    if contiguous:
        assignment = np.tile(labels, (space.dim, 1))
        return RibbonSplit(space, n_ribbons, assignment, None)
    if seed is None or int(seed) < 0:
        raise ValueError(f"seed must be a non-negative integer for a shuffled split, got {seed}")
    children = np.random.SeedSequence([int(seed), 0x51B0]).spawn(space.dim)
    assignment = np.empty((space.dim, n_ribbons), dtype=np.int64)
    for j, child in enumerate(children):
        assignment[j] = np.random.default_rng(child).permutation(labels)
    assignment.setflags(write=False)
    return RibbonSplit(space, n_ribbons, assignment, int(seed))
