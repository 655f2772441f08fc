"""Package-relative folders, valid whatever the working directory.

nbmake runs every notebook from its own folder, so nothing in the course may use a relative path
such as ``../data``. Everything goes through these helpers instead.

* ``DATA_DIR``     -- small files shipped with the repository (``data/``); in a wheel
  (``pip install .``, not editable) the copy ``setup.py`` puts in the package
  (``iida_lite/_shipped/``).
* ``cache_dir()``  -- generated datasets and trained models; ignored by git. Override the
  location with the environment variable ``IIDA_CACHE``.
* ``results_dir()``-- results files written by experiments; ignored by git. Override with
  ``IIDA_RESULTS``.

In the course's repository (an editable install, or the checkout on ``sys.path``) the cache and
the results live in the checkout (``.cache/``, ``results/``); an installed wheel has no
checkout, so they default to the user's folders (``$XDG_CACHE_HOME/iida-lite``, by default
``~/.cache/iida-lite``, and ``$XDG_DATA_HOME/iida-lite/results``, by default
``~/.local/share/iida-lite/results``). What needs the repository itself (the notebooks, the
teaching folder, the README) asks for it with ``require_checkout``.
"""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent
REPO_DIR = PACKAGE_DIR.parent
SHIPPED_NAME = "_shipped"
"""The package folder a wheel carries ``data/`` in (``setup.py``'s ``BuildWithData``)."""
IN_CHECKOUT = (REPO_DIR / "pyproject.toml").is_file() and (REPO_DIR / "data").is_dir()
"""Whether the package runs from the course's repository rather than from an installed wheel."""
DATA_DIR = REPO_DIR / "data" if IN_CHECKOUT else PACKAGE_DIR / SHIPPED_NAME


def require_checkout(what: str) -> Path:
    """``REPO_DIR`` when the package runs from the course's repository; otherwise a
    ``FileNotFoundError`` that says ``what`` needs it and how to get one."""
    if not IN_CHECKOUT:
        raise FileNotFoundError(
            f"{what} needs the course's repository (notebooks/, teaching/, docs/), but this "
            f"iida_lite is an installed wheel ({PACKAGE_DIR}): clone the repository and "
            "install it with `pip install -e .`, or run from the clone")
    return REPO_DIR


def _user_folder(env_var: str, default: str, *parts: str) -> Path:
    """``$env_var/parts`` (an XDG base folder), ``~/default/parts`` when it is unset."""
    base = os.environ.get(env_var) or str(Path.home() / default)
    return Path(base).expanduser().joinpath(*parts)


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
    default = (REPO_DIR / ".cache" if IN_CHECKOUT
               else _user_folder("XDG_CACHE_HOME", ".cache", "iida-lite"))
    return _folder("IIDA_CACHE", default)


def results_dir() -> Path:
    """Folder for experiment results files (created on first use)."""
    default = (REPO_DIR / "results" if IN_CHECKOUT
               else _user_folder("XDG_DATA_HOME", ".local/share", "iida-lite", "results"))
    return _folder("IIDA_RESULTS", default)
