"""Offscreen rendering of MuJoCo scenes, with a clear error when no OpenGL context exists.

Headless machines render through EGL (Mesa's llvmpipe works without a GPU): set
``MUJOCO_GL=egl`` *before* the first ``import mujoco`` (``import iida_lite.envs`` does this for
you when no display is attached and mujoco is not imported yet). Debian/Ubuntu packages:
``libegl1 libegl-mesa0 libgl1-mesa-dri``. The fallback is ``MUJOCO_GL=osmesa`` with
``libosmesa6`` (Mesa >= 25.1 dropped OSMesa).
"""

from __future__ import annotations

import mujoco
import numpy as np

from iida_lite.gl import backend_name

INSTALL_HINT = (
    "install the EGL libraries (Debian/Ubuntu: `apt-get install -y libegl1 libegl-mesa0 "
    "libgl1-mesa-dri`) and set MUJOCO_GL=egl before the first `import mujoco`; or use "
    "MUJOCO_GL=osmesa with `libosmesa6`"
)


class RenderUnavailableError(RuntimeError):
    """No OpenGL context could be created for offscreen rendering."""


CameraLike = mujoco.MjvCamera | str | int | None


def _ensure_framebuffer(model: mujoco.MjModel, width: int, height: int) -> None:
    """Enlarge the model's offscreen framebuffer to at least ``width x height`` pixels."""
    vis = model.vis.global_
    vis.offwidth = max(int(vis.offwidth), int(width))
    vis.offheight = max(int(vis.offheight), int(height))


class OffscreenRenderer:
    """A reusable offscreen renderer for one model (faster than ``render_frame`` for many frames).

    Use as a context manager::

        with OffscreenRenderer(model, 480, 360) as r:
            frames = [r.frame(data) for data in datas]

    Raises ``RenderUnavailableError`` (with what to install) when no GL context can be made.
    """

    def __init__(self, model: mujoco.MjModel, width: int = 480, height: int = 360) -> None:
        if int(width) < 1 or int(height) < 1:
            raise ValueError(f"width and height must be positive, got {width} x {height}")
        _ensure_framebuffer(model, width, height)
        self.model = model
        try:
            self._renderer = mujoco.Renderer(model, height=int(height), width=int(width))
        except Exception as exc:  # any GL/platform failure: say what to do instead
            backend = backend_name()
            raise RenderUnavailableError(
                f"cannot create an OpenGL context for offscreen rendering (MUJOCO_GL="
                f"{backend}): {type(exc).__name__}: {exc}. To fix it, {INSTALL_HINT}."
            ) from None

    def frame(self, data: mujoco.MjData, camera: CameraLike = None) -> np.ndarray:
        """RGB frame ``(height, width, 3)`` uint8 of ``data``; ``camera`` is an ``MjvCamera``,
        a camera name or id, or ``None`` for the default free camera."""
        if camera is None:
            self._renderer.update_scene(data)
        else:
            self._renderer.update_scene(data, camera=camera)
        return self._renderer.render().copy()

    def close(self) -> None:
        """Release the GL context."""
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> OffscreenRenderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def render_frame(model: mujoco.MjModel, data: mujoco.MjData, width: int = 480, height: int = 360,
                 camera: CameraLike = None) -> np.ndarray:
    """Render one RGB frame ``(height, width, 3)`` uint8 of ``data``.

    Enlarges ``model.vis.global_.offwidth/offheight`` when the frame is larger than the
    framebuffer. Raises ``RenderUnavailableError`` when no GL context can be made.
    """
    with OffscreenRenderer(model, width, height) as renderer:
        return renderer.frame(data, camera)


def rendering_available() -> tuple[bool, str]:
    """``(True, "")`` when a tiny scene renders, else ``(False, reason)`` (for skipping tests)."""
    spec = mujoco.MjSpec()
    spec.worldbody.add_light(pos=[0, 0, 1])
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    try:
        render_frame(model, data, 32, 24)
    except RenderUnavailableError as exc:
        return False, str(exc)
    return True, ""
