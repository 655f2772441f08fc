"""Rewrite the generated parts of the repository's pages from ``data/results/``.

    python scripts/make_docs.py            # rewrite what changed
    python scripts/make_docs.py --check    # exit 1 if a page differs from the shipped files

The results page (``docs/results.md``, between ``report.BEGIN`` and ``report.END``), the
README's headline (``report.HEADLINE_BEGIN`` ... ``HEADLINE_END``) and the claims ledger
(``docs/claims.md``, ``claims.CLAIMS_BEGIN`` ... ``CLAIMS_END``) are rendered by the package
(``iida_lite.experiments.report``, ``iida_lite.experiments.claims``) and written here: the
pages are the repository's, so the writer lives beside them, outside the importable package
(an installed wheel has no README to rewrite). ``tests/test_readme_numbers.py`` checks the
pages against the blocks, and the prose of the results page with ``unbacked_numbers``.
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from iida_lite.experiments import paper
from iida_lite.experiments.claims import CLAIMS_BEGIN, CLAIMS_END, claims_block
from iida_lite.experiments.report import (
    BEGIN,
    END,
    HEADLINE_BEGIN,
    HEADLINE_END,
    headline_block,
    results_block,
)

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
RESULTS_PAGE = ROOT / "docs" / "results.md"
CLAIMS_PAGE = ROOT / "docs" / "claims.md"


def replace_block(text: str, block: str, begin: str = BEGIN, end: str = END) -> str:
    """``text`` with the part between ``begin`` and ``end`` (inclusive) replaced by ``block``;
    ``ValueError`` when the markers are missing or out of order."""
    i, j = text.find(begin), text.find(end)
    if i < 0 or j < i:
        raise ValueError(f"the file lacks the markers {begin!r} ... {end!r}")
    return text[:i] + block + text[j + len(end):]


NUMBER = re.compile(r"(?<![\w.])[-+−]?\d+(?:[  ]\d{3})*(?:\.\d+)?(?:e[-+]?\d+)?%?(?![\w])")


def numbers_in(text: str) -> list[str]:
    """Every number in ``text`` as written (thousands separated by spaces joined, a trailing %
    kept), outside code spans and links."""
    text = re.sub(r"`[^`]*`", " ", text)
    text = re.sub(r"\]\([^)]*\)", "]", text)
    return [re.sub(r"[  ]", "", n).replace("−", "-") for n in NUMBER.findall(text)]


def paper_numbers() -> set[str]:
    """Numbers the paper prints that the results page may quote (Table I, reductions)."""
    out = set()
    for rows in paper.TABLE_I.values():
        for v in rows.values():
            if v:
                out |= {f"{v[0]:.2f}", f"{v[1]:.2f}"}
    out |= {f"{100 * r:.0f}%" for r in paper.REDUCTION.values()}
    return out


def results_section(text: str) -> str:
    """The results page's "Results so far" section (up to the next ``## `` heading)."""
    i = text.find("## Results so far")
    if i < 0:
        raise ValueError("the results page has no '## Results so far' section")
    j = text.find("\n## ", i + 3)
    return text[i:] if j < 0 else text[i:j]


def unbacked_numbers(text: str, settings: set[str]) -> list[str]:
    """Numbers of the results section's prose (outside the generated block) that appear
    neither in the generated block, nor among the paper's numbers, nor in ``settings``."""
    section = results_section(text)
    i, j = section.find(BEGIN), section.find(END)
    if i < 0 or j < i:
        raise ValueError("the results section lacks the generated block")
    block = section[i:j]
    prose = section[:i] + section[j + len(END):]
    allowed = set(numbers_in(block)) | paper_numbers() | settings
    return [n for n in numbers_in(prose) if n not in allowed]


def write_docs(page: Path = RESULTS_PAGE, readme: Path = README,
               claims_page: Path = CLAIMS_PAGE, check: bool = False) -> list[Path]:
    """Rewrite the generated blocks of the results page, the README's headline and the claims
    ledger; returns the pages that changed (with ``check``: that would change, written
    nowhere)."""
    changed = []
    for path, block, begin, end in ((page, results_block(), BEGIN, END),
                                    (readme, headline_block(), HEADLINE_BEGIN, HEADLINE_END),
                                    (claims_page, claims_block(), CLAIMS_BEGIN, CLAIMS_END)):
        text = path.read_text()
        new = replace_block(text, block, begin, end)
        if new != text:
            changed.append(path)
            if not check:
                path.write_text(new)
    return changed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 when a page differs from data/results/")
    args = parser.parse_args(argv)
    changed = write_docs(check=args.check)
    names = ", ".join(p.relative_to(ROOT).as_posix() for p in changed) or "none"
    if args.check:
        print(f"pages out of date: {names}")
        return 1 if changed else 0
    print(f"pages rewritten: {names}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
