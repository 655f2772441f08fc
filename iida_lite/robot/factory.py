"""Building an arm by name: ``make_robot("sim" | "ur" | <registered name>, **config)``.

Kept apart from the contract (``iida_lite.robot.contract``), which every backend imports: the
factory imports the backends (lazily), so the contract never imports them.
"""

from __future__ import annotations

from typing import Any

from iida_lite.checks import ArgumentError
from iida_lite.robot.contract import SliderRobot

ENTRY_POINT_GROUP = "iida_lite.robots"
"""Entry-point group through which other packages register arms: ``name = "pkg.mod:Class"``."""


def make_robot(kind: str = "sim", **config: Any) -> SliderRobot:
    """Build an arm; backends are imported only when asked for (ur_rtde only for ``"ur"``).

    Args:
        kind: ``"sim"`` (``SimSliderRobot``), ``"ur"`` (``URSliderRobot``) or the name of an
            arm registered in the ``iida_lite.robots`` entry-point group.
        **config: keyword arguments of the backend's constructor (each checks its own: a
            ``seed=2.7`` is refused, not truncated to 2).

    Raises ``ArgumentError`` for a ``kind`` that is not a string, ``ValueError`` for an unknown
    one (both name it).
    """
    if not isinstance(kind, str):
        raise ArgumentError(f"kind must be a robot name (a str: 'sim', 'ur' or a registered "
                            f"arm); got {kind!r}")
    if kind == "sim":
        # lazy: backends load only when asked for (ur_rtde, MuJoCo and OpenCV are heavy)
        from iida_lite.robot.sim import SimSliderRobot

        return SimSliderRobot(**config)
    if kind == "ur":
        # lazy: backends load only when asked for (ur_rtde, MuJoCo and OpenCV are heavy)
        from iida_lite.robot.ur import URSliderRobot

        return URSliderRobot(**config)
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == kind:
            return ep.load()(**config)
    raise ValueError(f"unknown robot kind {kind!r}; allowed: 'sim', 'ur' or an arm registered in "
                     f"the {ENTRY_POINT_GROUP!r} entry-point group")
