"""Tiny value checks shared by the configuration dataclasses (TrainConfig, IMAMLConfig)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def is_int(v: Any) -> bool:
    """A Python or numpy integer, not a bool."""
    return isinstance(v, int | np.integer) and not isinstance(v, bool)


def is_num(v: Any) -> bool:
    """A finite Python or numpy number, not a bool."""
    return isinstance(v, int | float | np.number) and not isinstance(v, bool) and math.isfinite(v)
