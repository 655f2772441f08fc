"""Reference solutions of the notebooks' exercises (teachers: delete from student copies)."""

from __future__ import annotations

G = 9.81


def slide_distance(v: float, mu: float) -> float:
    """Distance (m) a puck released at speed ``v`` (m/s) slides under friction ``mu``."""
    return v**2 / (2 * mu * G)
