"""One figure style for the whole course, with a fixed colour per method.

Every figure that compares methods takes its colours from ``METHOD_COLORS`` through
``method_color(name)``, so a reader learns once that, say, domain randomisation is grey.
"""

from __future__ import annotations

import matplotlib as mpl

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

#: Colours of the three ribbon splits.
SPLIT_COLORS: dict[str, str] = {"train": "#56B4E9", "val": "#F0E442", "test": "#D55E00"}


def method_color(name: str) -> str:
    """Colour of a method; raises ``KeyError`` listing the known names."""
    try:
        return METHOD_COLORS[name]
    except KeyError:
        raise KeyError(f"unknown method {name!r}; known: {sorted(METHOD_COLORS)}") from None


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
