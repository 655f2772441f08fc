"""House rules every notebook and every source file must keep."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
COURSE = ["00_welcome", "01_mdp_families", "02_context_datasets", "03_average_pooling",
          "04_rnn_encoder", "05_transformer_encoder", "06_baselines", "07_multistep_bodies",
          "08_multistep_models", "09_latent_analysis", "10_robot_sliding"]
TEMPLATE = ["you will learn", "prerequisites", "expected cpu runtime", "your turn",
            "what happens if", "summary",
            "references"]


def load(path):
    return json.loads(path.read_text())


def test_there_are_notebooks_and_they_follow_the_course_map():
    assert NOTEBOOKS, "no notebooks found"
    for path in NOTEBOOKS:
        assert path.stem in COURSE, f"{path.name} is not in the course map {COURSE}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_stripped_and_uses_python3(path):
    nb = load(path)
    assert nb["metadata"]["kernelspec"]["name"] == "python3"
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] == "code":
            assert cell.get("outputs") == [], f"cell {i} has outputs"
            assert cell.get("execution_count") is None, f"cell {i} has an execution count"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_first_code_cell_calls_the_setup_helper(path):
    code = [c for c in load(path)["cells"] if c["cell_type"] == "code"]
    assert code and "notebook_setup(" in "".join(code[0]["source"])


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_follows_the_chapter_template(path):
    nb = load(path)
    text = "\n".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "markdown")
    low = text.lower()
    missing = [t for t in TEMPLATE if t not in low]
    assert not missing, f"{path.name} lacks template sections {missing}"
    assert text.lstrip().startswith("# "), "the first markdown cell starts with a title"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_uses_no_relative_data_paths(path):
    src = "\n".join("".join(c["source"]) for c in load(path)["cells"])
    assert not re.search(r"['\"]\.\./", src), "use iida_lite.paths, never '../'"


def test_strip_script_agrees():
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "strip_notebooks.py"),
                          "--check"], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout


def test_ruff_is_clean():
    ruff = shutil.which("ruff")
    if ruff is None:
        pytest.fail("ruff is not installed; pip install -r requirements.txt")
    out = subprocess.run([ruff, "check", "iida_lite", "tests", "benchmarks", "scripts",
                          "notebooks"],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


SUBPACKAGES = {"envs", "data", "models", "robot", "train", "planning", "analysis", "experiments",
               "course"}


def package_modules_named(nb) -> set[str]:
    """The ``iida_lite`` modules and subpackages a notebook's import lines name: the module of
    ``from M import ...`` (and a subpackage imported from the root), or ``import M``."""
    import ast

    named = set()
    for cell in nb["cells"]:
        if cell["cell_type"] != "code":
            continue
        for node in ast.walk(ast.parse(cell["source"])):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("iida_lite"):
                named.add(node.module)
                if node.module == "iida_lite":
                    named |= {f"iida_lite.{a.name}" for a in node.names if a.name in SUBPACKAGES}
            elif isinstance(node, ast.Import):
                named |= {a.name for a in node.names if a.name.startswith("iida_lite")}
    return named


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_imports_a_handful_of_package_modules(path):
    named = package_modules_named(load(path))
    assert len(named) <= 5, f"{path.name} imports {len(named)} iida_lite modules: {sorted(named)}"
    internal = {m for m in named if m.count(".") >= 2}
    assert not internal, f"{path.name} imports internals {sorted(internal)}; import the room"


#: Chapters whose research bookkeeping (per-seed differences, end-status counts, commands and
#: notes of the shipped files, a study's full tables) sits in collapsed details cells (#32).
BOOKKEEPING = ["06_baselines", "08_multistep_models", "09_latent_analysis", "10_robot_sliding"]
#: Calls whose whole output is bookkeeping: only a details cell may make them.
BOOKKEEPING_CALLS = ("render_details(", "render_study(", "block_details(")


def is_details_cell(cell) -> bool:
    return "details" in cell.get("metadata", {}).get("tags", [])


@pytest.mark.parametrize("name", BOOKKEEPING)
def test_bookkeeping_sits_in_collapsed_details_cells(name):
    cells = load(ROOT / "notebooks" / f"{name}.ipynb")["cells"]
    details = [i for i, c in enumerate(cells) if is_details_cell(c)]
    assert details, f"{name} has no details cell"
    for i in details:
        cell = cells[i]
        assert cell["cell_type"] == "code"
        assert cell["metadata"].get("jupyter") == {"source_hidden": True,
                                                   "outputs_hidden": True}, \
            f"{name} cell {i}: a details cell opens collapsed"
        above = cells[i - 1]
        assert above["cell_type"] == "markdown" and above["source"].startswith("**Details**"), \
            f"{name} cell {i}: a markdown line above a details cell says what it holds"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_main_text_prints_tables_without_their_bookkeeping(path):
    for i, cell in enumerate(load(path)["cells"]):
        if cell["cell_type"] != "code" or is_details_cell(cell):
            continue
        src = "".join(cell["source"])
        for call in BOOKKEEPING_CALLS:
            assert call not in src, f"{path.name} cell {i}: {call[:-1]} belongs in a details cell"
        for line in src.splitlines():
            if "render_table(" in line:
                assert "details=False" in line, \
                    f"{path.name} cell {i}: render_table in the main text needs details=False"
