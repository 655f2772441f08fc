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
          "04_rnn_encoder", "05_transformer_encoder", "06_baselines", "07_multistep_mujoco",
          "08_latent_analysis", "09_robot_sliding"]
TEMPLATE = ["you will learn", "prerequisites", "expected cpu runtime", "your turn", "summary",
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
    out = subprocess.run([ruff, "check", "iida_lite", "tests", "benchmarks", "scripts"],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
