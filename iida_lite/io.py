"""Files the package writes and reads: atomic writes, JSON, and the versions every file records.

Every file of the course -- datasets, checkpoints, results, policies, figures -- is written
through ``atomic_path``: the bytes go to a temporary file in the same folder, which is renamed
over the target only when the write has finished, so a crash or a kill never leaves half a file,
and a failed write removes its temporary file.
"""

from __future__ import annotations

import contextlib
import json
import os
import platform
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite import __version__


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it over ``path`` once the block succeeds.

    The parent folder is created when missing. On any exception (``KeyboardInterrupt``
    included) the temporary file is removed and the exception propagates; ``path`` keeps its
    old content.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def json_default(obj: Any) -> Any:
    """``json.dumps(default=...)`` for numpy scalars and arrays and paths."""
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot write {type(obj).__name__} to JSON")


def write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON to ``path`` atomically (never half a file)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=1, default=json_default) + "\n")
    return path


def read_json_file(path: str | Path, fmt: str, version: int, what: str) -> dict[str, Any]:
    """Read a JSON file of ``format == fmt`` and ``version``; clear errors for a missing,
    damaged or foreign file (``what`` names the kind in messages)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no {what} file at {path}")
    try:
        res = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path} is not valid JSON (damaged {what} file?): {err}") from err
    if not isinstance(res, dict) or res.get("format") != fmt or res.get("version") != version:
        raise ValueError(f"{path} is not an iida-lite {what} file of version {version}")
    return res


def library_versions() -> dict[str, str]:
    """Versions recorded in every results and policy file (iida_lite, python, torch, mujoco,
    gymnasium, numpy)."""
    import gymnasium
    import mujoco
    import torch


    return {"iida_lite": __version__, "python": platform.python_version(),
            "torch": torch.__version__, "mujoco": mujoco.__version__,
            "gymnasium": gymnasium.__version__, "numpy": np.__version__}
