"""The course's three run modes, read from the environment, and where shipped checkpoints live.

* ``smoke`` -- ``IIDA_MODE=smoke`` or ``IIDA_SMOKE=1`` (the test default): tiny data and models
  trained on the spot, so CI exercises every training path in about a minute per notebook.
* ``load``  -- nothing set (a reader's default) or ``IIDA_MODE=load``: the chapters' models are
  read from the small checkpoints shipped in ``data/checkpoints/`` (cpu scale, seed 0), so live
  cells show well-trained models in seconds; a model without a shipped checkpoint is trained.
* ``full``  -- ``IIDA_MODE=full`` or ``IIDA_SMOKE=0``: everything retrained at paper scale.

``IIDA_CHECKPOINTS`` points the shipped-checkpoint folder elsewhere; ``IIDA_CHECKPOINTS_BUILD=1``
makes load mode write every model it had to train into that folder (how
``python -m iida_lite checkpoints build`` makes them); ``IIDA_CHECKPOINTS_STRICT=1`` makes a
model without a shipped checkpoint an error in load mode instead of a warning.

Besides ``paths`` (folders) and ``gl`` (the rendering backend), this module is the only place
below the course room and the command line that reads the environment (``tests/test_layout.py``
checks it): also the run tag of a reproduce run (``IIDA_RUN_TAG``, inherited by worker
processes and job arrays) and the command recorded in a checkpoint manifest
(``IIDA_CHECKPOINTS_COMMAND``).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from iida_lite.paths import DATA_DIR

MODES = ("smoke", "load", "full")
_SMOKE_VALUES = {"1": True, "true": True, "yes": True, "0": False, "false": False, "no": False}


def run_mode() -> str:
    """``"smoke"``, ``"load"`` or ``"full"`` from ``IIDA_MODE`` / ``IIDA_SMOKE``.

    Raises ``ValueError`` for a value it does not understand, or when the two disagree.
    """
    mode = os.environ.get("IIDA_MODE")
    smoke = os.environ.get("IIDA_SMOKE")
    if mode is not None:
        mode = mode.strip().lower()
        if mode not in MODES:
            raise ValueError(f"IIDA_MODE={os.environ['IIDA_MODE']!r} is not understood; allowed: "
                             f"{', '.join(MODES)} (unset: load)")
    if smoke is not None:
        raw = smoke.strip().lower()
        if raw not in _SMOKE_VALUES:  # an empty value too: it would silently pick a mode
            raise ValueError(
                f"IIDA_SMOKE={smoke!r} is not understood; use IIDA_SMOKE=1 for smoke mode "
                "(small and fast) or IIDA_SMOKE=0 for the full experiment, or unset it and use "
                "IIDA_MODE=smoke|load|full")
        implied = "smoke" if _SMOKE_VALUES[raw] else "full"
        if mode is not None and mode != implied:
            raise ValueError(f"IIDA_MODE={mode!r} and IIDA_SMOKE={smoke!r} ({implied}) disagree; "
                             "set only one of them")
        return implied
    return mode if mode is not None else "load"


def default_to_full() -> None:
    """Make full mode the default of this process (the command line, benchmarks): code that
    runs experiments trains what it is asked and never picks up shipped checkpoints. A mode
    set in the environment is kept."""
    if "IIDA_MODE" not in os.environ and "IIDA_SMOKE" not in os.environ:
        os.environ["IIDA_MODE"] = "full"


def smoke_mode() -> bool:
    """Whether the run mode is ``smoke``; an unknown value raises ``ValueError``."""
    return run_mode() == "smoke"


def checkpoint_dir() -> Path:
    """The folder of shipped checkpoints: ``IIDA_CHECKPOINTS`` or ``data/checkpoints``."""
    raw = os.environ.get("IIDA_CHECKPOINTS")
    if raw is not None and not raw.strip():
        raise ValueError("IIDA_CHECKPOINTS is set but empty; set it to a folder or unset it "
                         f"(default {DATA_DIR / 'checkpoints'})")
    path = Path(raw).expanduser() if raw is not None else DATA_DIR / "checkpoints"
    if path.exists() and not path.is_dir():
        raise NotADirectoryError(f"IIDA_CHECKPOINTS={raw!r} is a file, not a folder")
    return path


def strict_checkpoints() -> bool:
    """Whether ``IIDA_CHECKPOINTS_STRICT=1`` makes a missing shipped checkpoint an error in load
    mode (how a release checks that every notebook loads everything it shows)."""
    raw = os.environ.get("IIDA_CHECKPOINTS_STRICT", "0").strip().lower()
    if raw not in _SMOKE_VALUES:
        raise ValueError(f"IIDA_CHECKPOINTS_STRICT={raw!r} is not understood; use 1 or 0")
    return _SMOKE_VALUES[raw]


def building_checkpoints() -> bool:
    """Whether ``IIDA_CHECKPOINTS_BUILD=1`` asks load mode to save what it trains."""
    raw = os.environ.get("IIDA_CHECKPOINTS_BUILD", "0").strip().lower()
    if raw not in _SMOKE_VALUES:
        raise ValueError(f"IIDA_CHECKPOINTS_BUILD={raw!r} is not understood; use 1 or 0")
    return _SMOKE_VALUES[raw]


@dataclass(frozen=True)
class RunSettings:
    """How a process obtains its models, decided once (``from_environment``, by
    ``course.notebook_setup`` or the command line) and passed down to ``train_method``.

    Attributes:
        mode: ``"smoke"``, ``"load"`` or ``"full"`` (``run_mode``).
        checkpoints: the shipped-checkpoint folder (``checkpoint_dir``).
        strict: load mode: a model without a valid shipped checkpoint is an error
            (``strict_checkpoints``), not a warning.
        build: load mode: ship every model trained (``building_checkpoints``).
        command: the command a checkpoint manifest records for what ``build`` ships.
    """

    mode: str = "full"
    checkpoints: Path = field(default_factory=lambda: DATA_DIR / "checkpoints")
    strict: bool = False
    build: bool = False
    command: str = "IIDA_CHECKPOINTS_BUILD=1 (by hand)"

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {list(MODES)}; got {self.mode!r}")
        object.__setattr__(self, "checkpoints", Path(self.checkpoints))

    @classmethod
    def from_environment(cls) -> RunSettings:
        """The settings of ``IIDA_MODE``/``IIDA_SMOKE``, ``IIDA_CHECKPOINTS``,
        ``IIDA_CHECKPOINTS_STRICT``, ``IIDA_CHECKPOINTS_BUILD`` and
        ``IIDA_CHECKPOINTS_COMMAND`` (clear errors for values they do not understand)."""
        return cls(mode=run_mode(), checkpoints=checkpoint_dir(), strict=strict_checkpoints(),
                   build=building_checkpoints(), command=checkpoints_command())

    @property
    def load(self) -> bool:
        """Whether shipped checkpoints come first (load mode)."""
        return self.mode == "load"


_DECIDED: list[RunSettings] = []


def decide(run: RunSettings) -> RunSettings:
    """Record ``run`` as this process's run settings (``notebook_setup`` and the command line
    call it once): ``current_run_settings`` returns it from then on, and a ``train_method``
    called without ``run`` (a notebook's cell) uses it instead of reading the environment
    again. Returns ``run``."""
    if not isinstance(run, RunSettings):
        raise TypeError(f"decide() takes a RunSettings; got {run!r}")
    _DECIDED[:] = [run]
    return run


def forget_decision() -> None:
    """Undo ``decide``: the environment's settings apply again (tests call it between
    tests, so one test's ``notebook_setup`` never decides another's mode)."""
    _DECIDED.clear()


def current_run_settings() -> RunSettings:
    """The run settings ``decide`` recorded, or, in a process that never decided (a Python
    prompt, a test), ``RunSettings.from_environment()``."""
    return _DECIDED[0] if _DECIDED else RunSettings.from_environment()


RUN_TAG_ENV = "IIDA_RUN_TAG"
"""The environment variable of the current run tag (``run_tag``): worker processes and job
arrays inherit it, so the models they train are logged under their reproduce run."""


def current_run_tag() -> str:
    """The run tag of this process (``RUN_TAG_ENV``), "" when none is set."""
    return os.environ.get(RUN_TAG_ENV, "")


@contextlib.contextmanager
def run_tag(tag: str | None) -> Iterator[None]:
    """``$IIDA_RUN_TAG`` set to ``tag`` for the block (left as it is for None), then put back
    as it was, also when the block raises."""
    if tag is None:
        yield
        return
    before = os.environ.get(RUN_TAG_ENV)
    os.environ[RUN_TAG_ENV] = tag
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(RUN_TAG_ENV, None)
        else:
            os.environ[RUN_TAG_ENV] = before


def checkpoints_command() -> str:
    """The command a checkpoint manifest records for models built in load mode:
    ``IIDA_CHECKPOINTS_COMMAND`` (``checkpoints build`` sets it for its notebook kernels), or
    a note that they were built by hand."""
    return os.environ.get("IIDA_CHECKPOINTS_COMMAND", "IIDA_CHECKPOINTS_BUILD=1 (by hand)")
