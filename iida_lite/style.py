"""One figure style for the whole course, with a fixed colour per method.

Every figure that compares methods takes its colours from ``METHOD_COLORS`` through
``method_color(name)``, so a reader learns once that, say, domain randomisation is grey.
"""

from __future__ import annotations

import io
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import matplotlib as mpl
import numpy as np

from iida_lite.checks import UnknownNameError

#: Fixed colour of every method in every figure (colour-blind safe Okabe-Ito palette).
METHOD_COLORS: dict[str, str] = {
    "iida-mean": "#0072B2",  # blue
    "iida-lstm": "#009E73",  # green
    "iida-transformer": "#CC79A7",  # purple
    "dr": "#7F7F7F",  # grey
    "imaml": "#E69F00",  # orange
    "explicit": "#D55E00",  # vermillion
    "truth": "#000000",  # ground truth / simulator
}

#: Human-readable labels used in legends and tables.
METHOD_LABELS: dict[str, str] = {
    "iida-mean": "IIDA (average)",
    "iida-lstm": "IIDA (LSTM)",
    "iida-transformer": "IIDA (transformer)",
    "dr": "Domain randomisation",
    "imaml": "iMAML",
    "explicit": "Explicit ID",
    "truth": "Simulator",
}

#: Column headers for tables a notebook prints (at most 11 characters: "IIDA (transformer)"
#: would be cut or widen the table past the column).
SHORT_LABELS: dict[str, str] = {"dr": "DR", "imaml": "iMAML", "explicit": "explicit ID",
                                "iida-mean": "average", "iida-lstm": "LSTM",
                                "iida-transformer": "transformer"}

TASK_LABELS: dict[str, str] = {"slide_puck": "Slide Puck", "push_box": "Push Box",
                               "hopper": "Hopper", "swimmer": "Swimmer", "humanoid": "Humanoid",
                               "robot_slide": "Robot (simulated arm)"}
"""Display names of the tasks (results page, notebooks, figures)."""

#: Colours of the three ribbon splits.

SPLIT_COLORS: dict[str, str] = {"train": "#56B4E9", "val": "#F0E442", "test": "#D55E00"}


def method_color(name: str) -> str:
    """Colour of a method; raises ``KeyError`` listing the known names."""
    try:
        return METHOD_COLORS[name]
    except KeyError:
        raise UnknownNameError(f"unknown method {name!r}; known: {sorted(METHOD_COLORS)}") from None


def short_label(name: str) -> str:
    """A method's column header (``SHORT_LABELS``), or the name itself (``"oracle"``)."""
    return SHORT_LABELS.get(name, name)


def method_label(name: str) -> str:
    """Legend label of a method (falls back to the name itself)."""
    return METHOD_LABELS.get(name, name)


def variant_color(name: str) -> str | None:
    """Colour of a method or of a variant label that starts with one ("iida-lstm (variable N)");
    ``None`` for other names."""
    return METHOD_COLORS.get(name, METHOD_COLORS.get(name.split(" ")[0]))


def variant_label(name: str) -> str:
    """Legend label; a variant "iida-lstm (variable N)" becomes "IIDA (LSTM), variable N"."""
    base, _, variant = name.partition(" ")
    return method_label(name) if not variant else f"{method_label(base)}, {variant.strip('()')}"


def apply_style() -> None:
    """Apply the course's matplotlib defaults (readable fonts, light grid, tight layout)."""
    mpl.rcParams.update(
        {
            "figure.figsize": (6.4, 4.0),
            "figure.dpi": 100,
            "figure.constrained_layout.use": True,
            "font.size": 11,
            "axes.titlesize": 12,
            "axes.labelsize": 11,
            "axes.grid": True,
            "grid.alpha": 0.3,
            "axes.spines.top": False,
            "axes.spines.right": False,
            "legend.frameon": False,
            "image.cmap": "viridis",
        }
    )


#: Widest figure (inches at ``figure.dpi`` 100) that JupyterLab shows unscaled in a ~1000 px
#: notebook column; wider figures are shrunk until their labels are unreadable.
COLUMN_WIDTH_IN = 9.5


def _render(draw: Callable[..., str | None], figsize: tuple[float, float],
            values: dict[str, Any]) -> tuple[Any, str]:
    """``draw(fig, **values)`` on a fresh figure, as a PNG image and the text it returned."""
    from IPython.display import Image
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=100, layout="constrained")
    text = draw(fig, **values)
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return Image(data=buf.getvalue(), format="png"), "" if text is None else str(text)


def live_figure(draw: Callable[..., str | None], controls: Mapping[str, Any] | None = None,
                figsize: tuple[float, float] = (8.0, 3.5), rows: Sequence[Sequence[str]] = ()
                ) -> Any:
    """One figure that follows its controls: shown once, redrawn in place.

    ``draw(fig, **values)`` draws on a fresh matplotlib figure and returns the line printed
    under it (or None); ``values`` are the controls' values (``{argument name: ipywidget}``).
    The figure is an ordinary image output, which is what a run without a front end (nbmake,
    nbconvert) and a reopened notebook keep. When a control moves, that same output and the
    line below it are replaced (a display id), so JupyterLab shows one figure, never a stale
    fallback above a live copy. A redraw that raises prints its error in place of the line and
    re-raises (the kernel logs the traceback). ``rows`` groups controls into rows by name
    (default: one row of all). Returns the box of controls, or None without controls.
    """
    from IPython.display import DisplayHandle, display

    controls = dict(controls or {})
    box = None
    if controls:
        import ipywidgets as w

        groups = [list(r) for r in rows] or [list(controls)]
        box = w.VBox([w.HBox([controls[name] for name in r]) for r in groups])
        display(box)
    image, text = _render(draw, figsize, {k: c.value for k, c in controls.items()})
    fig_out, text_out = DisplayHandle(), DisplayHandle()  # also outside IPython (plain print)
    fig_out.display(image)
    text_out.display({"text/plain": text}, raw=True)

    def redraw(_change: Any = None) -> None:
        try:
            image, text = _render(draw, figsize, {k: c.value for k, c in controls.items()})
        except Exception as err:
            text_out.update({"text/plain": f"redraw failed: {type(err).__name__}: {err}"},
                            raw=True)
            raise
        fig_out.update(image)
        text_out.update({"text/plain": text}, raw=True)

    for control in controls.values():
        control.observe(redraw, names="value")
    return box


def panel_grid(n: int, ncols: int = 2, panel_height: float = 3.8,
               width: float = COLUMN_WIDTH_IN) -> tuple[Any, list[Any]]:
    """A figure of ``n`` panels, at most ``ncols`` per row, as wide as the notebook column
    (``width`` inches); returns ``(fig, axes)`` with the ``n`` axes in reading order (unused
    cells of the grid are removed)."""
    import matplotlib.pyplot as plt

    if n < 1:
        raise ValueError(f"panel_grid needs at least one panel; got {n}")
    cols = min(n, ncols)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width, panel_height * rows), squeeze=False)
    flat = list(axes.flat)
    for ax in flat[n:]:
        ax.remove()
    return fig, flat[:n]


#: Tick multiples of a log axis, sparsest first: decades, then 1-2-5, then every integer.
_LOG_SUBS = ((1.0,), (1.0, 2.0, 5.0), tuple(float(k) for k in range(1, 10)))


def readable_log_axis(ax: Any, axis: str = "x", min_ticks: int = 2) -> None:
    """Label a log ``axis`` ("x" or "y") of ``ax`` with at least ``min_ticks`` numbers.

    Matplotlib labels only the powers of ten, so an axis spanning less than a decade or two
    shows one number or none. This picks the sparsest of decades, 1-2-5 or 1-9 multiples that
    puts ``min_ticks`` labelled ticks inside the current limits (call it after plotting; the
    limits are kept), written plainly (``0.02``, ``1e-05``), and drops the minor ticks' labels."""
    from matplotlib import ticker

    if axis not in ("x", "y"):
        raise ValueError(f"axis must be 'x' or 'y'; got {axis!r}")
    target = ax.xaxis if axis == "x" else ax.yaxis
    if target.get_scale() != "log":
        raise ValueError(f"the {axis} axis is {target.get_scale()!r}, not 'log'")
    lo, hi = sorted(ax.get_xlim() if axis == "x" else ax.get_ylim())
    powers = np.arange(np.floor(np.log10(lo)), np.ceil(np.log10(hi)) + 1)
    for subs in _LOG_SUBS:
        ticks = [s * 10.0 ** p for p in powers for s in subs]
        if sum(lo <= t <= hi for t in ticks) >= min_ticks:
            break
    target.set_major_locator(ticker.LogLocator(base=10, subs=subs))
    target.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
    target.set_minor_formatter(ticker.NullFormatter())
    (ax.set_xlim if axis == "x" else ax.set_ylim)(lo, hi)


def count(n: int, noun: str) -> str:
    """``"1 seed"``, ``"3 seeds"``: a count and its noun, plural unless the count is one (the
    course never prints "seed(s)" or "1 paths")."""
    return f"{n} {noun}{'s' if n != 1 else ''}"
