"""The browser test can fail: a throwaway notebook whose cell errors and whose widget callbacks
raise must be reported, each in its own way."""

from __future__ import annotations

import nbformat
import pytest

from tests.browser.conftest import server_env
from tests.browser.harness import LabServer, Move, collect, move_widget, run_notebook

pytestmark = pytest.mark.browser

CELLS = [
    "import os, sys\nprint(os.environ['IIDA_SMOKE'], sys.version_info[:2])",
    # a live figure whose redraw raises once the slider leaves 0
    "import ipywidgets as w\nfrom iida_lite.course import live_figure\n\n"
    "def draw(fig, x=0):\n    fig.subplots().plot([0, 1], [0, 1 / (1 - x)])\n"
    "    return f'x = {x}'\n\n"
    "box = live_figure(draw, {'x': w.IntSlider(value=0, min=0, max=3, description='x')},\n"
    "                  figsize=(3, 2))",
    # interact shows its callback's traceback inside its Output widget
    "import ipywidgets as w\n\ndef show(y=0):\n    if y:\n"
    "        raise KeyError('raised on purpose')\n    print(f'y = {y}')\n\n"
    "w.interact(show, y=w.IntSlider(value=0, min=0, max=3, description='y'));",
    "raise ValueError('this cell errors on purpose')",
]


@pytest.fixture
def broken(tmp_path, chromium_path):
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    nb.cells = [nbformat.v4.new_code_cell(c) for c in CELLS]
    path = tmp_path / "broken.ipynb"
    nbformat.write(nb, path)
    server = LabServer([path], env=server_env())
    yield server
    server.close()


def test_the_harness_reports_an_erroring_cell_and_raising_widget_callbacks(broken, page):
    report = run_notebook(page, broken, "broken.ipynb", page.console_errors, timeout_s=120)
    assert any("ValueError: this cell errors on purpose" in e for e in report.errors), report
    assert not report.kernel and not report.widgets, report  # nothing else went wrong yet

    log0, console0 = broken.log_size(), len(page.console_errors)
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    with pytest.raises(PlaywrightTimeout):  # the figure never redraws: move_widget fails...
        move_widget(page, Move("x", keys=("ArrowRight",)), timeout_s=10)
    after = collect(page, broken, "broken.ipynb", page.console_errors, log0, console0)
    # ...and the kernel's traceback of the callback is reported
    assert any("ZeroDivisionError" in k for k in after.kernel), after

    with pytest.raises(PlaywrightTimeout):
        move_widget(page, Move("y", keys=("ArrowRight",)), timeout_s=10)
    after = collect(page, broken, "broken.ipynb", page.console_errors, log0, console0)
    assert any("widget output" in e and "raised on purpose" in e for e in after.errors), after
