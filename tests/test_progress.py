"""A saved notebook never shows a progress bar frozen at 0% (issue #32): ``progress_bar``
replaces its widget's output when it closes, which a real kernel records."""

from __future__ import annotations

import nbformat
import pytest

from tests.kernels import kernel_env

CELL = """
from iida_lite.progress import progress_bar
for _ in progress_bar(range(5), desc="transient", leave=False):
    pass
bar = progress_bar(total=3, desc="kept", leave=True)
for _ in range(3):
    bar.update(1)
bar.close()
print("done")
"""


def test_a_closed_bar_leaves_no_stale_text_in_the_saved_notebook(monkeypatch):
    pytest.importorskip("ipywidgets")
    from nbclient import NotebookClient

    for key, value in kernel_env().items():
        monkeypatch.setenv(key, value)
    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(CELL)])
    NotebookClient(nb, timeout=120, kernel_name="python3").execute()
    texts = []
    for out in nb.cells[0].outputs:
        if out.output_type == "stream":
            texts.append(out.text)
        else:
            texts.append(str(out.get("data", {}).get("text/plain", "")))
    joined = "\n".join(texts)
    assert "done" in joined
    assert "0%" not in joined.replace("100%", ""), joined  # the text copy made at display time
    assert "transient" not in joined  # a leave=False bar leaves nothing
    assert "kept: 100%" in joined and "3/3" in joined  # a kept bar says it finished
