"""Package-relative folders, valid whatever the working directory.

nbmake runs every notebook from its own folder, so nothing in the course may use a relative path
such as ``../data``. Everything goes through these helpers instead.

* ``DATA_DIR``     -- small files shipped with the repository (``data/``).
* ``cache_dir()``  -- generated datasets and trained models; ignored by git. Override the
  location with the environment variable ``IIDA_CACHE``.
* ``results_dir()``-- results files written by experiments; ignored by git. Override with
  ``IIDA_RESULTS``.
"""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_DIR = PACKAGE_DIR.parent
DATA_DIR = REPO_DIR / "data"


def _folder(env_var: str, default: Path) -> Path:
    raw = os.environ.get(env_var)
    if raw is not None and not raw.strip():
        raise ValueError(f"{env_var} is set but empty; set it to a folder or unset it (default "
                         f"{default})")
    path = Path(raw if raw is not None else default).expanduser()
    if path.exists() and not path.is_dir():
        source = f"{env_var}={raw!r}" if raw is not None else "the default"
        raise NotADirectoryError(f"{path} ({source}) is a file, not a folder; point {env_var} at "
                                 "a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise PermissionError(f"cannot create the folder {path} ({err.strerror}); set "
                              f"{env_var} to a writable folder") from err
    return path


def cache_dir() -> Path:
    """Folder for generated datasets and checkpoints (created on first use)."""
    return _folder("IIDA_CACHE", REPO_DIR / ".cache")


def results_dir() -> Path:
    """Folder for experiment results files (created on first use)."""
    return _folder("IIDA_RESULTS", REPO_DIR / "results")
