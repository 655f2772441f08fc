"""Progress bars that leave nothing stale in a saved notebook.

``tqdm.auto`` draws an ipywidgets bar in a notebook kernel. The notebook file keeps, beside the
widget, a text copy of the bar made when it was first displayed — "0%" — which is all that a
rendered copy (GitHub, nbviewer, an HTML export, a kernel without widgets) shows. ``progress_bar``
displays the widget under a display id and, when the bar closes, replaces that output: by the
finished bar (``leave=True``: its text copy then says 100%) or by nothing (``leave=False``). In
a terminal it is ``tqdm.auto``'s plain bar.
"""

from __future__ import annotations

import functools
from typing import Any

from tqdm.auto import tqdm as _auto_tqdm


def progress_bar(iterable: Any = None, **kwargs: Any) -> Any:
    """A ``tqdm.auto`` bar over ``iterable`` (or a manual one with ``total=``), with every
    ``tqdm`` keyword (``desc``, ``disable``, ``leave``, ...); see the module docstring for
    what it does differently in a notebook."""
    try:
        from tqdm.notebook import tqdm as notebook_tqdm
    except ImportError:  # no ipywidgets: tqdm.auto is the console bar
        return _auto_tqdm(iterable, **kwargs)
    if not issubclass(_auto_tqdm, notebook_tqdm):
        return _auto_tqdm(iterable, **kwargs)
    return _notebook_bar()(iterable, **kwargs)


@functools.cache
def _notebook_bar() -> type:
    from tqdm.notebook import tqdm as notebook_tqdm

    class NotebookBar(notebook_tqdm):
        """``tqdm.notebook.tqdm`` shown under a display id that ``close`` updates."""

        def __init__(self, *args: Any, **kwargs: Any) -> None:
            kwargs.pop("display", None)
            super().__init__(*args, display=False, **kwargs)
            self._handle = None
            if not self.disable:
                from IPython.display import display

                self._handle = display(self.container, display_id=True)

        def close(self) -> None:
            handle, self._handle = getattr(self, "_handle", None), None
            leave = self.leave
            super().close()
            if handle is not None:
                if leave:  # the finished widget; its text copy is the final meter
                    handle.update(self.container)
                else:  # a transient bar leaves no output at all
                    handle.update({"text/plain": ""}, raw=True)

    return NotebookBar
