"""Every notebook of the course, opened and run in a real JupyterLab (``pytest -m browser``).

For each notebook: run all cells in smoke mode, fail on any error output, stderr, widget that
does not display, browser console error or kernel traceback; save a screenshot; then save, close
and reopen it and fail if it does not reopen cleanly. Notebooks with widgets are listed in
``WIDGETS``: each control is moved and its figure must redraw (one visible image, whose source
changes) with its printed value following. A new widget notebook is one more entry there.
"""

from __future__ import annotations

import pytest

from tests.browser.conftest import results_dir
from tests.browser.gallery import add_to_gallery
from tests.browser.harness import (
    REPO,
    Move,
    collect,
    move_widget,
    run_notebook,
    save_and_reopen,
    screenshot,
)

pytestmark = pytest.mark.browser

NOTEBOOKS = sorted(p.name for p in (REPO / "notebooks").glob("*.ipynb"))

# notebook -> the controls to move, in order (labels as the student sees them)
WIDGETS: dict[str, tuple[Move, ...]] = {
    "01_mdp_families.ipynb": (Move("floor friction", keys=("ArrowRight", "ArrowRight")),
                              Move("floor friction", keys=("ArrowLeft",))),
    "09_latent_analysis.ipynb": (Move("N", keys=("ArrowLeft",) * 4),
                                 Move("encoder", option=1),
                                 Move("env", keys=("ArrowRight",))),
}


@pytest.mark.parametrize("name", NOTEBOOKS)
def test_notebook_in_jupyterlab(name, lab, page):
    report = run_notebook(page, lab, name, page.console_errors)
    print(report)
    moved = []
    log0, console0 = lab.log_size(), len(page.console_errors)
    if not report.problems:
        for move in WIDGETS.get(name, ()):
            before, after, seconds = move_widget(page, move)
            moved.append((move, before, after, seconds))
            print(f"  {move.label}: {before['value']} -> {after['value']}, redrawn in "
                  f"{seconds:.2f} s")
    shot = results_dir() / name.replace(".ipynb", ".png")
    screenshot(page, shot)
    add_to_gallery(shot)
    assert not report.problems, str(report)
    for move, _before, after, _seconds in moved:
        assert after["n_images"] == 1, f"{move.label}: {after['n_images']} figures visible, not one"
        assert after["readoutFits"], f"{move.label}: readout {after['value']!r} is cut"
        assert after["labelFits"], f"{move.label}: label is cut"
        assert after["options"] is None or after["options"] > 1, \
            f"{move.label}: a dropdown with a single option"
    late = collect(page, lab, name, page.console_errors, log0, console0)
    assert not late.problems, f"after moving the widgets: {late}"
    reopened = save_and_reopen(page, lab, name, page.console_errors)
    assert not reopened.problems, f"after saving and reopening: {reopened}"

