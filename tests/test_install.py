"""A non-editable install works without the checkout: the wheel (``setup.py``'s build hook)
carries ``data/``, ``paths`` finds it inside the package, the cache and the results go to the
user's folders instead of site-packages, and chapter 00 and ``checkpoints verify`` run from
another folder with nothing of the repository on the path."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from iida_lite.paths import REPO_DIR


def _copy_tracked(dest: Path) -> Path:
    """The repository's files as a fresh clone has them (tracked and not ignored), so no
    cache, build folder or egg-info of this checkout leaks into the wheel."""
    if shutil.which("git") is None or not (REPO_DIR / ".git").exists():
        if os.environ.get("CI", "").lower() == "true":
            pytest.fail("the install test needs the git checkout that CI clones")
        pytest.skip("not a git checkout: cannot list the files a wheel is built from")
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=REPO_DIR,
                           check=True, capture_output=True).stdout.decode().split("\0")
    for rel in filter(None, files):
        src = REPO_DIR / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    return dest


def test_a_wheel_install_runs_chapter_00_and_verifies_its_checkpoints(tmp_path):
    src = _copy_tracked(tmp_path / "src")
    dist = tmp_path / "dist"
    # the wheel is built from the source distribution, as `python -m build` and an install
    # from an index do (so the sdist must carry data/), with this interpreter's setuptools (no
    # download); then installed into a fresh venv that sees the other requirements through
    # the system site-packages
    sdist = subprocess.run([sys.executable, "-c", "from setuptools import build_meta as b; "
                            f"print(b.build_sdist({str(dist)!r}))"], cwd=src, check=True,
                           capture_output=True, text=True).stdout.split()[-1]
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps",
                    "--no-build-isolation", "-w", str(dist), str(dist / sdist)], check=True,
                   capture_output=True)
    (wheel,) = dist.glob("iida_lite-*.whl")
    env_dir = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--system-site-packages", str(env_dir)],
                   check=True)
    python = env_dir / "bin" / "python"
    subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-deps", str(wheel)],
                   check=True, capture_output=True)

    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    home = tmp_path / "home"
    env = {k: v for k, v in os.environ.items()
           if not k.startswith("IIDA_") and k not in ("PYTHONPATH", "XDG_CACHE_HOME",
                                                      "XDG_DATA_HOME")}
    env.update(HOME=str(home), MUJOCO_GL=env.get("MUJOCO_GL", "egl"))

    def run(*args: str) -> str:
        out = subprocess.run([str(python), *args], cwd=elsewhere, env=env, text=True,
                             capture_output=True, timeout=600)
        assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
        return out.stdout

    where = run("-c", "import iida_lite, iida_lite.paths as p; print(iida_lite.__file__); "
                      "print(p.IN_CHECKOUT); print(p.DATA_DIR); print(p.cache_dir()); "
                      "print(p.results_dir())").split("\n")
    site = env_dir / "lib"
    assert Path(where[0]).is_relative_to(site), where  # the wheel, not this checkout
    assert where[1] == "False"
    assert Path(where[2]).is_relative_to(site) and (Path(where[2]) / "checkpoints").is_dir()
    assert Path(where[3]) == home / ".cache" / "iida-lite"
    assert Path(where[4]) == home / ".local" / "share" / "iida-lite" / "results"

    assert "every shipped checkpoint matches" in run("-m", "iida_lite", "checkpoints", "verify")
    shutil.copy(REPO_DIR / "notebooks" / "00_welcome.ipynb", elsewhere)
    run("-m", "pytest", "-q", "-p", "no:cacheprovider", "-o", "addopts=", "--nbmake",
        "00_welcome.ipynb")
    refused = subprocess.run([str(python), "-m", "iida_lite", "course", "export", "--chapter",
                              "03", "--out", str(elsewhere / "course")], cwd=elsewhere,
                             env=env, text=True, capture_output=True)
    assert refused.returncode != 0
    assert "needs the course's repository" in refused.stdout + refused.stderr
