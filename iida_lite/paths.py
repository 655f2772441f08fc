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
    path = Path(os.environ.get(env_var, default)).expanduser()
    path.mkdir(parents=True, exist_ok=True)
    return path


def cache_dir() -> Path:
    """Folder for generated datasets and checkpoints (created on first use)."""
    return _folder("IIDA_CACHE", REPO_DIR / ".cache")


def results_dir() -> Path:
    """Folder for experiment results files (created on first use)."""
    return _folder("IIDA_RESULTS", REPO_DIR / "results")
