"""Build hook: a wheel (``pip install .``) carries the shipped ``data/`` folder as
``iida_lite/_shipped/``, so a non-editable install finds its checkpoints, policies, results
and robot logs (``iida_lite.paths.DATA_DIR``). An editable install (``pip install -e .``)
reads ``data/`` in the checkout and copies nothing. Everything else is in pyproject.toml."""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py

SHIPPED = "_shipped"  # iida_lite.paths.SHIPPED_NAME


class BuildWithData(build_py):
    """``build_py`` that also copies ``data/`` into the built package (not when editable)."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        source = Path(__file__).resolve().parent / "data"
        if not source.is_dir():
            raise FileNotFoundError(f"no data/ folder beside {__file__}: the wheel needs it")
        target = Path(self.build_lib) / "iida_lite" / SHIPPED
        if target.exists():
            shutil.rmtree(target)  # never ship a stale copy of an older build
        shutil.copytree(source, target, ignore=shutil.ignore_patterns(".*.lock", "__pycache__"))


setup(cmdclass={"build_py": BuildWithData})
