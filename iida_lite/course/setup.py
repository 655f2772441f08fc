"""The one setup helper that the first code cell of every notebook calls.

    cfg = iida_lite.notebook_setup()

reads the run mode (``iida_lite.modes``: ``IIDA_MODE=smoke|load|full``, or ``IIDA_SMOKE=1`` for
smoke and ``IIDA_SMOKE=0`` for full; nothing set means load), seeds Python, numpy and torch,
picks ``cuda`` when available (else ``cpu``), makes MuJoCo render offscreen when no display is
attached, applies the figure style and prints a one-line summary.
"""

from __future__ import annotations

import os
import platform
import random
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from iida_lite import __version__
from iida_lite.checks import is_int
from iida_lite.gl import configure_rendering
from iida_lite.modes import (  # noqa: F401 - run_mode and smoke_mode re-exported
    MODES,
    RunSettings,
    decide,
    run_mode,
    smoke_mode,
)
from iida_lite.style import apply_style

T = TypeVar("T")

_UNSET = object()


def seed_everything(seed: int) -> None:
    """Seed Python's ``random``, numpy's legacy global generator and torch (CPU and CUDA)."""
    import torch

    random.seed(seed)
    np.random.seed(seed % 2**32)  # noqa: NPY002 - seeds legacy np.random users too
    torch.manual_seed(seed)


def pick_device() -> str:
    """``"cuda"`` when a GPU is usable, else ``"cpu"``."""
    import torch

    return "cuda" if torch.cuda.is_available() else "cpu"


@dataclass(frozen=True)
class NotebookConfig:
    """What ``notebook_setup`` decided, passed on to every experiment of a notebook.

    Attributes:
        mode: ``"smoke"`` (tiny models trained on the spot), ``"load"`` (shipped checkpoints,
            the default) or ``"full"`` (paper scale, everything retrained).
        seed: the seed everything was seeded with.
        device: ``"cuda"`` or ``"cpu"``.
        render_backend: value of ``MUJOCO_GL`` used for offscreen rendering.
    """

    mode: str
    seed: int
    device: str
    render_backend: str

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ValueError(f"unknown mode {self.mode!r}; allowed: {list(MODES)}")

    @property
    def smoke(self) -> bool:
        """True in smoke mode (shrunk data, epochs, seeds and populations)."""
        return self.mode == "smoke"

    @property
    def load(self) -> bool:
        """True in load mode (the chapters' models come from shipped checkpoints)."""
        return self.mode == "load"

    def pick(self, smoke: T, full: T, load: T | object = _UNSET) -> T:
        """The value for this mode: ``smoke``, ``full``, or ``load`` (default: ``full``)."""
        if self.mode == "smoke":
            return smoke
        if self.mode == "load" and load is not _UNSET:
            return load  # type: ignore[return-value]
        return full


def notebook_setup(seed: int = 0, verbose: bool = True) -> NotebookConfig:
    """Prepare a notebook: mode, seeds, device, rendering backend, figure style.

    Args:
        seed: seed for Python, numpy and torch.
        verbose: print a one-line summary (versions, device, mode).

    Returns:
        A frozen ``NotebookConfig``.
    """
    if not is_int(seed):
        raise ValueError(f"notebook_setup(seed=...) needs an int seed, e.g. seed=0; got "
                         f"{seed!r} ({type(seed).__name__})")
    # the run mode and checkpoint options, decided once for this kernel (``modes.decide``);
    # a bad IIDA_MODE / IIDA_SMOKE fails here, before anything else is done
    run = decide(RunSettings.from_environment())
    mode = run.mode
    backend = configure_rendering()
    missing = []
    for name in ("torch", "mujoco", "matplotlib"):
        try:
            __import__(name)
        except ImportError:
            missing.append(name)
    if missing:
        raise ImportError(
            f"missing package(s) {missing}; install the course with "
            "`pip install -r requirements.txt` from the repository root"
        )
    import mujoco
    import torch

    seed_everything(seed)
    device = pick_device()
    apply_style()
    cfg = NotebookConfig(mode=mode, seed=seed, device=device, render_backend=backend)
    if verbose:
        print(
            f"iida-lite {__version__} | python {platform.python_version()} | torch "
            f"{torch.__version__} | mujoco {mujoco.__version__} | device {device} | "
            f"mode {cfg.mode} | seed {seed}"
        )
    return cfg


def environment_report(check_rendering: bool = True) -> dict[str, str]:
    """Versions of the course's packages, the device, and whether offscreen rendering works.

    Returns ``{item: status}`` and prints it as a small table. Never raises: a missing package or
    a broken GL stack is reported with what to do about it.
    """
    report: dict[str, str] = {"python": platform.python_version()}
    for name in ("torch", "mujoco", "gymnasium", "numpy", "matplotlib", "sklearn", "ipywidgets",
                 "tqdm"):
        try:
            mod = __import__(name)
            report[name] = getattr(mod, "__version__", "installed")
        except ImportError:
            report[name] = "MISSING: pip install -r requirements.txt"
    try:
        import torch

        report["device"] = pick_device()
        report["torch threads"] = str(torch.get_num_threads())
    except ImportError:
        report["device"] = "unknown (torch missing)"
    report["MUJOCO_GL"] = os.environ.get("MUJOCO_GL", "unset")
    if check_rendering:
        report["offscreen rendering"] = _rendering_status()
    width = max(len(k) for k in report)
    for key, value in report.items():
        print(f"{key:<{width}}  {value}")
    return report


def _rendering_status() -> str:
    try:
        import mujoco

        model = mujoco.MjModel.from_xml_string(
            "<mujoco><worldbody><light pos='0 0 1'/><geom type='sphere' size='.1'/>"
            "</worldbody></mujoco>")
        with mujoco.Renderer(model, 32, 32) as renderer:
            data = mujoco.MjData(model)
            mujoco.mj_forward(model, data)
            renderer.update_scene(data)
            renderer.render()
        return "ok"
    except Exception as err:  # noqa: BLE001 - any GL failure is reported, not raised
        return (f"unavailable ({type(err).__name__}: {str(err)[:80]}); install Debian packages "
                "libegl1 libegl-mesa0 libgl1-mesa-dri and set MUJOCO_GL=egl before importing "
                "mujoco")
