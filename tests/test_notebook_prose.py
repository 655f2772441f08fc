"""Notebook markdown never types a number that a cell computes.

A measured number belongs in the output of the cell that computes it (or in a results file that a
cell reads and prints), so that the prose cannot drift from what the reader sees in smoke, load
and full mode. The markdown may still state fixed facts: the paper's own numbers (everything in
``iida_lite.experiments.paper``, in a cell that says it quotes the paper), physical constants
and settings of an experiment, each listed in ``FIXED`` with its reason. The numbers looked for
are the ones results are written in: decimals (``4.42``), scientific notation (``1.7e-5``,
``1.7 × 10⁻⁵``), percentages (``41 %``) and ratios (``3.5×``); whole numbers in running text are
counts and settings (``8 context points``), and code spans and LaTeX are left out (they hold
settings and symbols). A computed number that happens to equal one of the paper's, in a cell
that cites the paper, is not caught.
"""

import json
import re
from pathlib import Path

import pytest

import iida_lite.experiments.paper as paper

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("[0-9][0-9]_*.ipynb"))

#: Numbers that are facts, not measurements: {value: reason}.
FIXED: dict[str, str] = {
    "9.81": "gravity, m/s^2",
}
#: Notebooks whose prose still types computed numbers (the teaching pass removes each one from
#: this set as it moves those numbers into cell outputs; the set must end empty).
PENDING: set[str] = set()

NUMBER = re.compile(r"(?<![\w.^{_-])(\d+\.\d+(?:e-?\d+)?|\d+(?:\.\d+)?e-?\d+"
                    r"|\d+(?:\.\d+)?(?=\s*%)|\d+(?:\.\d+)?(?=\s*[×x](?![\w]))"
                    r"|\d+(?:\.\d+)?(?=\s*×\s*10))")


def _norm(text: str) -> str:
    return f"{float(text):g}"


def paper_numbers() -> set[str]:
    """Every number literal of ``iida_lite.experiments.paper`` (the paper's tables and text),
    with percentages of its fractions (``0.84`` -> ``84``)."""
    source = Path(paper.__file__).read_text()
    out = set()
    for lit in re.findall(r"(?<![\w.])\d+(?:\.\d+)?(?:e-?\d+)?", source):
        out.add(_norm(lit))
        if "." in lit and float(lit) < 1:
            out.add(_norm(f"{100 * float(lit):.4g}"))
    return out


def typed_numbers(markdown: str) -> list[str]:
    """Result-like numbers in ``markdown`` outside code spans, fenced code and LaTeX."""
    text = re.sub(r"```.*?```", " ", markdown, flags=re.S)
    text = re.sub(r"`[^`]*`", " ", text)
    text = re.sub(r"\$\$.*?\$\$", " ", text, flags=re.S)
    text = re.sub(r"\$[^$]*\$", " ", text)
    text = re.sub(r"\]\([^)]*\)", "]", text)  # link targets
    return [m.group(0) for m in NUMBER.finditer(text)]


def cites_the_paper(markdown: str) -> bool:
    """A cell may quote the paper's numbers only where it says it is quoting the paper."""
    return re.search(r"\b(paper|Table I|Table II|original)", markdown, re.I) is not None


def unbacked(path: Path) -> list[tuple[int, str]]:
    nb = json.loads(path.read_text())
    out = []
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "markdown":
            continue
        text = "".join(cell["source"])
        allowed = set(FIXED) | (paper_numbers() if cites_the_paper(text) else set())
        out += [(i, n) for n in typed_numbers(text) if _norm(n) not in allowed]
    return out


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_markdown_types_no_computed_number(path):
    found = unbacked(path)
    if path.name in PENDING:
        assert found, f"{path.name} is clean now: remove it from PENDING"
        pytest.xfail(f"teaching pass pending: {found[:5]}")
    assert not found, (f"{path.name}: markdown cells type numbers that a cell should print "
                       f"(cell, number): {found}; move them into the output of the cell that "
                       "computes them, or list a fixed fact in FIXED with its reason")


def test_the_detector_flags_results_and_spares_facts_code_and_latex():
    md = ("IIDA reaches 1.7e-5 m² here, 41 % below DR and 6.93× better; the paper's 4.42 and "
          "gravity 9.81 stay. `steps=0.25` and $\\sigma = 0.1$ are code and maths; 8 points.")
    assert typed_numbers(md) == ["1.7e-5", "41", "6.93", "4.42", "9.81"]
    allowed = paper_numbers() | set(FIXED)
    assert [n for n in typed_numbers(md) if _norm(n) not in allowed] == ["1.7e-5", "41", "6.93"]
    assert "84" in paper_numbers()  # the paper's 84% reduction, written as a fraction
    assert cites_the_paper(md) and not cites_the_paper("ours: 4.42 here")


def test_pending_ends_empty_or_names_real_notebooks():
    names = {p.name for p in NOTEBOOKS}
    assert PENDING <= names
