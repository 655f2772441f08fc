"""Offscreen rendering: choose MuJoCo's OpenGL backend before MuJoCo is first imported."""

from __future__ import annotations

import os
import platform
import sys

#: Values of ``MUJOCO_GL`` that turn MuJoCo's rendering off (as MuJoCo reads them).
_OFF = ("disable", "disabled", "off", "false", "0")
#: Values that mean "the platform's default backend" (glfw; cgl on macOS).
_DEFAULT = ("", "enable", "enabled", "on", "true", "1")


class RenderBackendError(ValueError):
    """``MUJOCO_GL`` names no backend MuJoCo knows (MuJoCo itself would fail at ``import``)."""


def rendering_backends(system: str | None = None) -> tuple[str, ...]:
    """The OpenGL backends ``MUJOCO_GL`` may name on ``system`` (default: this machine's
    ``platform.system()``): ``egl``, ``osmesa``, ``glfw`` and ``glx`` on Linux, ``glfw`` and
    ``wgl`` / ``cgl`` on Windows / macOS; the list MuJoCo's ``gl_context`` accepts, less its
    on/off spellings."""
    system = platform.system() if system is None else system
    if system == "Linux":
        return ("egl", "osmesa", "glfw", "glx")
    return ("glfw", *{"Windows": ("wgl",), "Darwin": ("cgl",)}.get(system, ()))


def check_backend(value: str | None) -> str | None:
    """``value`` (a ``MUJOCO_GL`` setting; None: unset) if MuJoCo accepts it, compared as
    MuJoCo does (case and surrounding spaces ignored): a backend of ``rendering_backends()``,
    an on/off word (``"disable"`` turns rendering off) or empty. Otherwise
    ``RenderBackendError`` naming ``MUJOCO_GL``, the value and the allowed backends, raised
    before ``import mujoco`` can fail with a traceback."""
    if value is None:
        return None
    key = str(value).lower().strip()
    backends = rendering_backends()
    if key in backends or key in _OFF or key in _DEFAULT:
        return value
    shown = ", ".join(backends)
    raise RenderBackendError(
        f"MUJOCO_GL={value!r} is not an OpenGL backend MuJoCo knows; allowed: {shown} "
        f"('disable' turns rendering off), or unset MUJOCO_GL (egl is then chosen when no "
        "display is attached). Set it before the first `import mujoco`, e.g. "
        "`export MUJOCO_GL=egl`")


def configure_rendering(check: bool = True) -> str:
    """Set ``MUJOCO_GL=egl`` (and ``PYOPENGL_PLATFORM``) when it is unset and no display exists;
    return the backend in use.

    Must run before the first ``import mujoco`` (also through gymnasium) to take effect;
    ``import iida_lite.envs`` and ``import iida_lite.robot`` call it first thing. With
    ``check`` (the default) a ``MUJOCO_GL`` that MuJoCo would refuse raises
    ``RenderBackendError`` (``check_backend``); ``import iida_lite`` itself passes
    ``check=False``, so the parts of the package that never load MuJoCo still import.
    """
    if check:
        check_backend(os.environ.get("MUJOCO_GL"))
    if "MUJOCO_GL" not in os.environ and not os.environ.get("DISPLAY"):
        if "mujoco" in sys.modules:
            return "unset (mujoco was imported before setup; rendering may fail headless)"
        os.environ["MUJOCO_GL"] = "egl"
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    return os.environ.get("MUJOCO_GL", "glfw")


def backend_name() -> str:
    """The rendering backend this process asked MuJoCo for, as error messages name it:
    ``MUJOCO_GL``'s value, or ``"unset (glfw)"``."""
    return os.environ.get("MUJOCO_GL", "unset (glfw)")
