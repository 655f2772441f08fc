"""Fixtures of the browser test: one JupyterLab server and one chromium for the whole run.

No browser (or no Playwright) skips these tests with the reason, so ``pytest -m browser`` on a
laptop without chromium still passes; under ``CI=true`` the same absence is a failure.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.browser.harness import REPO, LabServer, find_chromium


def _unavailable(reason: str) -> None:
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"browser test cannot run under CI=true: {reason}", pytrace=False)
    pytest.skip(reason)


@pytest.fixture(scope="session")
def chromium_path() -> str:
    path = find_chromium()
    if path is None:
        _unavailable("no chromium found (apt-get install chromium fonts-liberation, or set "
                     "IIDA_CHROMIUM)")
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        _unavailable("Playwright is not installed (pip install -r tests/browser/requirements.txt)")
    return path


@pytest.fixture(scope="session")
def browser(chromium_path):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium_path,
                              args=["--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage"])
        yield b
        b.close()


def server_env() -> dict[str, str]:
    """Smoke mode, and the very caches the nbmake run just filled (no training again)."""
    from iida_lite.paths import cache_dir

    return {"IIDA_SMOKE": "1", "IIDA_CACHE": str(cache_dir()),
            "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1"),
            "MKL_NUM_THREADS": os.environ.get("MKL_NUM_THREADS", "1")}


@pytest.fixture(scope="session")
def lab(chromium_path):
    server = LabServer(sorted((REPO / "notebooks").glob("*.ipynb")), env=server_env())
    yield server
    server.close()


@pytest.fixture
def page(browser):
    """A fresh page whose console errors (and uncaught page errors) are collected."""
    context = browser.new_context(viewport={"width": 1280, "height": 900})
    pg = context.new_page()
    pg.console_errors = []
    pg.on("console", lambda m: m.type == "error" and pg.console_errors.append(
        f"{m.text[:300]} ({m.location.get('url', '')[-60:]})"))
    pg.on("pageerror", lambda e: pg.console_errors.append(f"page error: {e}"[:300]))
    pg.set_default_timeout(60_000)
    yield pg
    context.close()


def results_dir() -> Path:
    """Where the full-size screenshots go (ignored by git; ``IIDA_RESULTS`` moves it)."""
    from iida_lite.paths import results_dir as base

    out = base() / "browser"
    out.mkdir(parents=True, exist_ok=True)
    return out
