"""The README and docs/ cannot drift from the code: every module path they name resolves,
every command they show parses with the real parser, every sub-command has its section in
docs/cli.md, the architecture page's floors are the ones tests/test_layout.py enforces, and the
README stays short and links every page."""

from __future__ import annotations

import importlib
import re
import shlex
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
DOCS = REPO / "docs"
PAGES = sorted(DOCS.rglob("*.md"))
TEXTS = [REPO / "README.md", *PAGES]
REQUIRED = ["modes.md", "cli.md", "results.md", "differences.md", "scaling.md",
            "architecture.md", "teaching.md", "robot.md", "methods/dr.md", "methods/explicit_id.md",
            "methods/imaml.md", "methods/iida.md", "methods/cem.md"]
MODULE = re.compile(r"\biida_lite(?:\.[A-Za-z_][A-Za-z0-9_]*)+")


def _strip_links(text: str) -> str:
    return re.sub(r"\]\([^)]*\)", "]", text)


def module_paths(text: str) -> set[str]:
    """Every dotted ``iida_lite.x.y`` name in ``text`` (outside link targets)."""
    return {m.rstrip(".") for m in MODULE.findall(_strip_links(text))}


def resolves(dotted: str) -> bool:
    """Whether ``dotted`` is a module of the package or an attribute of one."""
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ModuleNotFoundError:
            continue
        for name in parts[k:]:
            if not hasattr(obj, name):
                return False
            obj = getattr(obj, name)
        return True
    return False


def commands(text: str) -> list[tuple[str, bool]]:
    """``(command, whole)`` for every ``python -m iida_lite ...`` in ``text``: the lines of
    fenced code blocks (``whole``: the full line must parse) and inline code spans (whole
    unless they hold a placeholder such as ``<task>`` or ``...``)."""
    out = []
    for block in re.findall(r"```(?:bash)?\n(.*?)```", text, flags=re.S):
        joined = block.replace("\\\n", " ")
        for line in joined.splitlines():
            line = line.split("#", 1)[0].strip()
            if line.startswith("python -m iida_lite"):
                out.append((line, True))
    for span in re.findall(r"`([^`]*)`", re.sub(r"```.*?```", "", text, flags=re.S)):
        span = " ".join(span.split())
        words = span.split()
        # a span naming a command (lower case; `python -m iida_lite COMMAND` is generic)
        if span.startswith("python -m iida_lite") and len(words) > 3 and re.fullmatch(
                r"[a-z][a-z0-9-]*", words[3]):
            out.append((span, not re.search(r"<|\.\.\.|NN|[A-Z]{2,}", span)))
    return out


def parse(parser, argv: list[str]) -> None:
    """Parse ``argv`` as the command line would (``policy`` parses its own arguments)."""
    if argv[:1] == ["policy"]:
        from iida_lite.data.policy_training import algorithm
        from iida_lite.data.policy_training import build_parser as policy_parser

        policy_parser(algorithm(argv[1:])).parse_args(argv[1:])
    else:
        parser.parse_args(argv)


@pytest.fixture(scope="module")
def parser():
    from iida_lite.__main__ import build_parser

    return build_parser()


def test_the_readme_fits_on_two_screens_and_links_every_page():
    readme = (REPO / "README.md").read_text()
    assert len(readme.splitlines()) <= 150
    for page in REQUIRED:
        assert (DOCS / page).is_file(), f"docs/{page} is missing"
        assert f"(docs/{page})" in readme, f"the README does not link docs/{page}"


def test_every_link_between_pages_resolves():
    for path in TEXTS:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", path.read_text()):
            if re.match(r"[a-z]+://", target):
                continue
            assert (path.parent / target).exists(), f"{path.relative_to(REPO)} links {target}"


@pytest.mark.parametrize("path", TEXTS, ids=lambda p: str(p.relative_to(REPO)))
def test_every_module_path_resolves(path):
    missing = sorted(d for d in module_paths(path.read_text()) if not resolves(d))
    assert not missing, f"{path.relative_to(REPO)} names what does not exist: {missing}"


@pytest.mark.parametrize("path", TEXTS, ids=lambda p: str(p.relative_to(REPO)))
def test_every_command_parses(path, parser):
    names = set(parser._subparsers._group_actions[0].choices)
    for command, whole in commands(path.read_text()):
        argv = shlex.split(command)[3:]
        assert argv and argv[0] in names, f"{path.name}: {command!r} is no command ({names})"
        if whole:
            try:
                parse(parser, argv)
            except SystemExit as err:
                raise AssertionError(f"{path.name}: {command!r} does not parse") from err


def test_every_command_has_its_section_in_cli_md(parser):
    text = (DOCS / "cli.md").read_text()
    for name in parser._subparsers._group_actions[0].choices:
        assert f"### `{name}`" in text, f"docs/cli.md has no section for `{name}`"


def test_the_architecture_floors_are_the_layout_tests_floors():
    from tests.test_layout import HELPERS, RANK

    rows = re.findall(r"^\| (\d+) \| ([^|]+) \|", (DOCS / "architecture.md").read_text(), re.M)
    found = {}
    for floor, room in rows:
        if room.startswith("helpers"):
            found["helpers"] = int(floor)
            assert set(re.findall(r"`(?:iida_lite\.)?(\w+)`", room)) == HELPERS
        elif room.startswith("command line"):
            found["cli"] = int(floor)
        else:
            found[re.search(r"iida_lite\.(\w+)", room).group(1)] = int(floor)
    assert found == RANK
    assert [int(f) for f, _ in rows] == sorted(int(f) for f, _ in rows)  # lowest floor first


def test_the_checks_catch_a_renamed_module_and_a_wrong_command(parser):
    """Shown once: a name changed in the docs fails both checks."""
    assert resolves("iida_lite.train.cached.load_verified")
    assert not resolves("iida_lite.train.cached.load_verifed")
    assert not resolves("iida_lite.trian.cached")
    with pytest.raises(SystemExit):
        parser.parse_args(shlex.split("checkpoints verfy"))
    with pytest.raises(SystemExit):
        parser.parse_args(shlex.split("table1 --task slide_puck --sclae cpu"))
    text = "```bash\npython -m iida_lite checkpoints verify --simulate  # both\n```\n" \
           "and `python -m iida_lite checkpoints build <notebook>`"
    assert commands(text) == [("python -m iida_lite checkpoints verify --simulate", True),
                              ("python -m iida_lite checkpoints build <notebook>", False)]


def test_the_readme_load_times_are_the_shipped_measurements():
    """The notebook table's load-mode times are those of ``benchmarks/bench_load_mode.py``'s
    shipped file (each chapter alone, strict load mode, empty cache), within the issue's 300 s."""
    import json

    doc = json.loads((REPO / "data" / "results" / "load-mode-times.json").read_text())
    assert doc["format"] == "iida-lite-load-mode-times"
    readme = (REPO / "README.md").read_text()
    rows = re.findall(r"^\| (\d\d) \| `(\w+)` \| [^|]+ \| (\d+) s \|$", readme, re.M)
    assert [stem for _, stem, _ in rows] == sorted(p.stem for p in
                                                   (REPO / "notebooks").glob("[0-9][0-9]_*.ipynb"))
    for _, stem, seconds in rows:
        run = doc["chapters"][stem]
        assert run["ok"], f"{stem} failed in the shipped measurement: {run['error']}"
        assert seconds == f"{run['seconds']:.0f}", f"{stem}: README {seconds} s, file {run}"
        assert run["seconds"] <= 300


def test_the_readme_cli_times_are_the_shipped_measurements():
    """The README's command-line start times and ratios are those of
    ``benchmarks/bench_cli_start.py``'s shipped file, and --help answers within a second."""
    import json

    doc = json.loads((REPO / "data" / "results" / "cli-start-times.json").read_text())
    assert doc["format"] == "iida-lite-cli-start-times"
    readme = (REPO / "README.md").read_text()
    h, r = doc["commands"]["help"], doc["commands"]["robot dry-run"]
    assert (f"`--help` answers in {h['now_s']} s ({h['ratio']}x faster than at {doc['base']})"
            in readme.replace("\n  ", " "))
    assert f"a robot dry run in {r['now_s']} s ({r['ratio']}x)" in readme.replace("\n  ", " ")
    assert h["now_s"] < 1.0
