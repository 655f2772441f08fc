"""Files the package writes and reads: atomic writes, locks, JSON, content digests, and the
versions every file records.

Every file of the course -- datasets, checkpoints, results, policies, figures -- is written
through ``atomic_path``: the bytes go to a temporary file in the same folder, which is renamed
over the target only when the write has finished, so a crash or a kill never leaves half a file.
A failed write removes its temporary file; a killed writer's temporary file (its process is
gone) is removed by the next write of the same target. ``update_json`` lets many processes
share one file: under an exclusive lock it re-reads the file, applies a change, and writes it
back, so no writer's change is lost.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import platform
import shlex
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite import __version__


def _temp_pattern(path: Path) -> str:
    return f".{path.name}.tmp"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, owned by someone else
        return True
    return True


def remove_stale_temps(path: str | Path) -> list[Path]:
    """Remove the temporary files that killed writers of ``path`` left behind (their process no
    longer exists on this machine); returns the removed paths."""
    path = Path(path)
    gone = []
    if not path.parent.is_dir():
        return gone
    for tmp in path.parent.glob(_temp_pattern(path) + "*"):
        suffix = tmp.name[len(_temp_pattern(path)):]
        if suffix.isdigit() and not _pid_alive(int(suffix)):
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
                gone.append(tmp)
    return gone


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it over ``path`` once the block succeeds.

    The parent folder is created when missing. On any exception (``KeyboardInterrupt``
    included) the temporary file is removed and the exception propagates; ``path`` keeps its
    old content. Temporary files of killed earlier writers are removed first.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temps(path)
    tmp = path.with_name(f"{_temp_pattern(path)}{os.getpid()}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


@contextlib.contextmanager
def locked(path: str | Path) -> Iterator[None]:
    """Hold an exclusive lock for ``path`` (``flock`` on a ``.<name>.lock`` file beside it) for
    the block. The kernel releases the lock when its holder dies, so a killed writer never
    blocks the others."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path.with_name(f".{path.name}.lock"), os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


def update_json(path: str | Path, change: Callable[[Any], Any]) -> Any:
    """Under ``locked(path)``: read ``path`` (``None`` when it does not exist), write
    ``change(old)`` atomically, and return it. Many processes may update one file this way
    without losing each other's changes."""
    path = Path(path)
    with locked(path):
        old = json.loads(path.read_text()) if path.exists() else None
        new = change(old)
        write_json(path, new)
    return new


def check_writable(folder: str | Path, what: str) -> Path:
    """Create ``folder`` if needed and prove that a file can be written there, before any long
    work starts; ``PermissionError``/``NotADirectoryError`` with what to do otherwise."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise NotADirectoryError(f"the {what} folder {folder} is a file, not a folder; point it "
                                 "at a folder (or remove the file)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".write-check-"):
            pass
    except OSError as err:
        raise PermissionError(f"cannot write to the {what} folder {folder} ({err.strerror}); "
                              "choose a writable folder before starting, nothing has been "
                              "computed yet") from err
    return folder


def digest(*parts: bytes | np.ndarray | str) -> str:
    """SHA-256 hex digest of byte strings, strings and arrays (an array contributes its dtype,
    shape and bytes, so equal digests mean equal content)."""
    h = hashlib.sha256()
    for part in parts:
        if isinstance(part, np.ndarray):
            arr = np.ascontiguousarray(part)
            h.update(f"{arr.dtype.str}{arr.shape}".encode())
            h.update(arr.tobytes())
        elif isinstance(part, str):
            h.update(part.encode())
        else:
            h.update(part)
        h.update(b"\0")
    return h.hexdigest()


def sha256_file(path: str | Path) -> str:
    """SHA-256 hex digest of a file's bytes (read in 1 MiB blocks)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def save_figure(fig: Any, path: str | Path, dpi: int = 120) -> Path:
    """``fig.savefig`` to ``path`` atomically (the format from the suffix, e.g. ``.png``)."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format=path.suffix.lstrip(".") or "png", dpi=dpi)
    return path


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


def read_json(path: str | Path, what: str) -> Any:
    """The parsed JSON at ``path``; clear errors for a missing or damaged file (``what`` names
    the kind in messages)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no {what} file at {path}")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"{path} is not valid JSON (damaged {what} file?): {err}") from err


def read_json_file(path: str | Path, fmt: str, version: int, what: str) -> dict[str, Any]:
    """Read a JSON file of ``format == fmt`` and ``version``; clear errors for a missing,
    damaged or foreign file (``what`` names the kind in messages)."""
    res = read_json(path, what)
    if not isinstance(res, dict) or res.get("format") != fmt or res.get("version") != version:
        raise ValueError(f"{path} is not an iida-lite {what} file of version {version}")
    return res


def file_header(fmt: str, version: int, command: str, config: Any) -> dict[str, Any]:
    """The fields every results file of the course starts with: its ``format`` and
    ``version``, the ``command`` that made it (default: this process's command line), its
    ``config``, the library ``versions`` and the ``created`` time."""
    return {"format": fmt, "version": version, "command": command or this_command(),
            "config": config, "versions": library_versions(),
            "created": time.strftime("%Y-%m-%d %H:%M:%S")}


def this_command() -> str:
    """This process's command line, for the ``command`` field of a file it writes; inside a
    Jupyter kernel (whose command line is the kernel launcher's, nothing a reader could rerun)
    the words ``"the Python API, from a notebook kernel"``."""
    launcher = Path(sys.argv[0]).name if sys.argv else ""
    if launcher in ("ipykernel_launcher.py", "__main__.py") and "ipykernel" in " ".join(sys.argv):
        return "the Python API, from a notebook kernel"
    return shlex.join(sys.argv)  # quoted: an empty argument ('') stays visible


def library_versions() -> dict[str, str]:
    """Versions recorded in every results and policy file (iida_lite, python, torch, mujoco,
    gymnasium, numpy)."""
    import gymnasium
    import mujoco
    import torch


    return {"iida_lite": __version__, "python": platform.python_version(),
            "torch": torch.__version__, "mujoco": mujoco.__version__,
            "gymnasium": gymnasium.__version__, "numpy": np.__version__}
