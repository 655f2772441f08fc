"""The browser test's own rules that need no browser (run by plain ``pytest``)."""

import pytest


def test_a_missing_browser_skips_on_a_laptop_and_fails_under_ci(monkeypatch):
    from tests.browser.conftest import _unavailable

    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception, match="no chromium"):
        _unavailable("no chromium found")
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI=true: no chromium"):
        _unavailable("no chromium found")


def test_find_chromium_honours_the_override(tmp_path, monkeypatch):
    from tests.browser.harness import find_chromium

    fake = tmp_path / "chromium"
    fake.write_text("")
    monkeypatch.setenv("IIDA_CHROMIUM", str(fake))
    assert find_chromium() == str(fake)


def test_every_widget_notebook_exists():
    from tests.browser.test_course import NOTEBOOKS, WIDGETS

    unknown = set(WIDGETS) - set(NOTEBOOKS)
    assert not unknown, f"WIDGETS names notebooks that do not exist: {unknown}"


def test_kernel_tracebacks_are_cut_to_their_exception_line():
    from tests.browser.harness import _traceback_at

    log = ("noise\nTraceback (most recent call last):\n  File \"a.py\", line 1, in f\n"
           "    1 / 0\nZeroDivisionError: division by zero\n[I server] next line\n")
    tb = _traceback_at(log, log.index("Traceback"))
    assert tb.startswith("Traceback") and tb.endswith("ZeroDivisionError: division by zero")
