"""The package's rooms and the one direction of their imports (read from the source with ast).

Rooms, lowest first: the helpers (``io``, ``checks``, ``paths``, ``modes``, ``style``, ``gl``,
``progress``) <- ``envs`` <- ``data`` <- ``models`` and ``robot`` <- ``train`` <- ``planning``
<- ``analysis`` <- ``experiments`` <- ``course`` and the command line. A module may import its
own room and the rooms below it, never a room above; ``robot`` never imports ``models`` or
``train``; model modules never import the model registry; and no chain of imports returns to
where it started.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parent.parent / "iida_lite"

RANK = {"helpers": 0, "envs": 1, "data": 2, "models": 3, "robot": 3, "train": 4,
        "planning": 5, "analysis": 6, "experiments": 7, "course": 8, "cli": 9}
HELPERS = {"io", "checks", "paths", "style", "gl", "modes", "progress"}


def module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def room(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1:
        return "package"  # iida_lite/__init__.py: lazy re-exports only
    if parts[1] == "__main__":
        return "cli"
    if parts[1] in HELPERS:
        return "helpers"
    return parts[1]


def imports(path: Path) -> list[tuple[str, int, bool]]:
    """``(imported iida_lite module, line, at module level)`` of every import in ``path``."""
    tree = ast.parse(path.read_text())
    top = {id(n) for n in tree.body}
    for node in tree.body:  # `if TYPE_CHECKING:` blocks count as module level
        if isinstance(node, ast.If):
            top |= {id(n) for n in node.body}
    out = []
    modules = {module_name(p) for p in PKG.rglob("*.py")}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("iida_lite"):
            for alias in node.names:
                if node.module == "iida_lite" and alias.name == "__version__":
                    continue  # the version constant: the package root imports nothing
                # `from iida_lite.x import y` may name the module x.y
                sub = f"{node.module}.{alias.name}"
                out.append((sub if sub in modules else node.module, node.lineno,
                            id(node) in top))
        elif isinstance(node, ast.Import):
            out += [(a.name, node.lineno, id(node) in top) for a in node.names
                    if a.name.startswith("iida_lite")]
    return out


SOURCES = sorted(PKG.rglob("*.py"))
GRAPH = {module_name(p): imports(p) for p in SOURCES}
PATHS = {module_name(p): p for p in SOURCES}


def test_every_module_lives_in_a_known_room():
    for mod in GRAPH:
        assert room(mod) in RANK or room(mod) == "package", f"{mod} is in no room of {RANK}"


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: module_name(p))
def test_imports_point_down_the_layers(path):
    mod = module_name(path)
    here = room(mod)
    if here == "package":
        # the one exception: the rendering helper, which must choose MuJoCo's GL backend
        # before any room imports MuJoCo (it imports only os and sys)
        assert [m for m, *_ in GRAPH[mod]] in ([], ["iida_lite.gl"]), (
            "iida_lite/__init__.py re-exports lazily and imports nothing but iida_lite.gl")
        return
    for target, line, _ in GRAPH[mod]:
        there = room(target)
        assert there != "package", f"{mod}:{line} imports the package root; import the room"
        if there == here:
            continue
        assert RANK[there] < RANK[here], (
            f"{mod}:{line} imports {target}: room {here!r} may not import room {there!r} "
            f"(order: {sorted(RANK, key=RANK.get)})")
        if here == "robot":
            assert there not in ("models", "train"), f"{mod}:{line}: robot imports {there}"


def test_model_modules_never_import_the_registry():
    for mod, deps in GRAPH.items():
        if mod.startswith("iida_lite.models.") and mod != "iida_lite.models.registry":
            assert "iida_lite.models.registry" not in {t for t, _, _ in deps}, mod


def test_analysis_never_trains():
    """Analysis reads trained models; it never imports a training entry point."""
    training = {"fit", "train_method", "compare", "train_test_grid"}
    for mod, path in PATHS.items():
        if room(mod) != "analysis":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("iida_lite"):
                names = {a.name for a in node.names} & training
                assert not names, f"{mod}:{node.lineno} imports {names}: analysis never trains"


def find_cycle(graph: dict[str, list[str]]) -> list[str] | None:
    """The first import cycle of ``graph`` (``module -> imported modules``), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for t in graph.get(m, []):
            if state.get(t) == 1:
                return stack[stack.index(t):] + [t]
            if t not in state and (found := visit(t)):
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in graph:
        if m not in state and (found := visit(m)):
            return found
    return None


def upward_imports(graph: dict[str, list[tuple[str, int, bool]]]) -> list[str]:
    """Every import of ``graph`` against the layer order, as ``module:line -> target``."""
    bad = []
    for mod, deps in graph.items():
        here = room(mod)
        for target, line, _ in deps:
            there = room(target)
            if here == "package" or there == here:
                continue
            if there == "package" or RANK[there] >= RANK[here] or (
                    here == "robot" and there in ("models", "train")):
                bad.append(f"{mod}:{line} -> {target}")
    return bad


def test_there_is_no_import_cycle():
    """Every import counts, function-local ones too: a lazy import that leads back to where it
    started is still a cycle in the design, even if Python tolerates it at run time."""
    graph = {m: sorted({t for t, _, _top in deps if t in GRAPH and t != m})
             for m, deps in GRAPH.items()}
    cycle = find_cycle(graph)
    assert cycle is None, "import cycle: " + " -> ".join(cycle)
    assert not upward_imports(GRAPH)


def test_a_cycle_and_an_upward_import_would_be_caught(tmp_path):
    """The checks above can fail: a made-up cycle and made-up upward imports are found."""
    assert find_cycle({"a": ["b"], "b": ["c"], "c": ["a"]}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": ["b"], "b": [], "c": ["a"]}) is None
    fake = tmp_path / "x.py"
    fake.write_text("from iida_lite.experiments.results import render_table\n")
    (target, line, top), = imports(fake)
    assert target == "iida_lite.experiments.results" and top
    bad = upward_imports({"iida_lite.envs.fake": [(target, line, top)],
                          "iida_lite.robot.fake": [("iida_lite.models.registry", 3, True)],
                          "iida_lite.data.fake": [("iida_lite.envs.task", 1, True)]})
    assert bad == ["iida_lite.envs.fake:1 -> iida_lite.experiments.results",
                   "iida_lite.robot.fake:3 -> iida_lite.models.registry"]


def test_function_local_imports_of_the_package_say_why():
    """A function-local import of a package module is allowed only with a comment on the line
    or the line above saying why (a heavy optional dependency, or a command's lazy loading)."""
    bad = []
    for path in SOURCES:
        lines = path.read_text().splitlines()
        mod = module_name(path)
        for target, line, top in GRAPH[mod]:
            if top or room(mod) == "cli":
                continue
            k = line - 1  # the comment may head a group of imports
            while k >= 1 and lines[k - 1].strip().startswith(("from ", "import ")):
                k -= 1
            above = lines[k - 1] if k >= 1 else ""
            if "#" not in lines[line - 1] and not above.strip().startswith("#"):
                bad.append(f"{mod}:{line} -> {target}")
    assert not bad, "function-local imports without a reason:\n" + "\n".join(bad)


#: The modules that may read the environment: the folders, the rendering backend and the run
#: modes (with the run tag), plus the course room and the command line above them.
ENV_READERS = ("iida_lite.paths", "iida_lite.gl", "iida_lite.modes")


def environment_reads(source: str) -> list[int]:
    """Lines of ``source`` that read the process environment: ``os.getenv``, ``os.environ``
    anywhere but as the target of an assignment or ``del``, ``from os import environ``."""
    tree = ast.parse(source)
    writes = {id(t.value) for node in ast.walk(tree)
              for t in getattr(node, "targets", [getattr(node, "target", None)])
              if isinstance(t, ast.Subscript) and not isinstance(node, ast.AugAssign)}
    lines = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                and node.value.id == "os" and node.attr in ("environ", "getenv", "environb"):
            if id(node) not in writes:
                lines.append(node.lineno)
        elif isinstance(node, ast.ImportFrom) and node.module == "os" \
                and any(a.name in ("environ", "getenv") for a in node.names):
            lines.append(node.lineno)
    return sorted(lines)


def test_only_paths_gl_and_modes_read_the_environment_below_the_course():
    """Settings reach the rooms as arguments: below the course room and the command line, the
    environment is read only where the folders, the rendering backend and the run modes are
    decided (``ENV_READERS``)."""
    offenders = []
    for path in sorted(PKG.rglob("*.py")):
        name = module_name(path)
        if name in ENV_READERS or room(name) in ("course", "cli"):
            continue
        offenders += [f"{name}:{line}" for line in environment_reads(path.read_text())]
    assert not offenders, f"environment read outside {ENV_READERS}: {offenders}"


def test_the_environment_check_sees_reads_and_lets_writes_pass():
    reads = environment_reads("import os\na = os.environ.get('X')\nb = 'Y' in os.environ\n"
                              "c = os.getenv('Z')\nfrom os import environ\n")
    assert reads == [2, 3, 4, 5]
    assert environment_reads("import os\nos.environ['X'] = '1'\ndel os.environ['X']\n") == []


def test_arms_are_built_through_make_robot_outside_the_robot_room():
    """Table II, the noise facts and the game build their arm with ``robot.make_robot``, the
    one entry point a real arm also comes through; only the robot room calls a backend's
    constructor."""
    backends = {"SimSliderRobot", "URSliderRobot"}
    offenders = []
    for path in sorted(PKG.rglob("*.py")):
        if room(module_name(path)) == "robot":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call):
                name = getattr(node.func, "id", getattr(node.func, "attr", None))
                if name in backends:
                    offenders.append(f"{module_name(path)}:{node.lineno}")
    assert not offenders, f"arm constructed directly instead of make_robot: {offenders}"


#: The scale tables of ``experiments/scales.py``: only the experiments room resolves a scale.
SCALE_TABLES = ("SCALE_TABLE", "scale_of", "METHOD_LR", "MethodScale",
                # the tables before #33 made them one, should they come back
                "PAPER_TRAINING", "CPU_TRAINING", "SMOKE_TRAINING", "CPU_METHOD")


def below_experiments() -> list[Path]:
    return [p for p in SOURCES if RANK.get(room(module_name(p)), -1) < RANK["experiments"]]


def experiment_config_uses(source: str) -> list[str]:
    """Where ``source`` receives or names an ``ExperimentConfig`` or a scale table: a
    parameter annotated with it, or any name or attribute spelled like it."""
    tree = ast.parse(source)
    out = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            for arg in [*node.args.args, *node.args.kwonlyargs, *node.args.posonlyargs]:
                if arg.annotation is not None and "ExperimentConfig" in ast.unparse(
                        arg.annotation):
                    out.append(f"{node.name}({arg.arg}: {ast.unparse(arg.annotation)})")
        name = (node.id if isinstance(node, ast.Name) else
                node.attr if isinstance(node, ast.Attribute) else None)
        if name in ("ExperimentConfig", *SCALE_TABLES):
            out.append(f"line {node.lineno}: {name}")
    return out


def test_a_config_reaches_the_rooms_below_experiments_resolved():
    """A Table I config reaches training as one resolved object (``TrainConfig``, model
    fields, a ``DatasetConfig``): no module below ``experiments/`` receives an
    ``ExperimentConfig`` or reads a scale table (with the import rules above, not even
    through a local import)."""
    offenders = {module_name(p): experiment_config_uses(p.read_text())
                 for p in below_experiments()}
    offenders = {k: v for k, v in offenders.items() if v}
    assert not offenders, f"modules below experiments/ that see its settings: {offenders}"
    assert len(below_experiments()) > 50  # the rooms were found


def test_the_settings_check_sees_a_parameter_and_a_table():
    src = ("def f(x: ExperimentConfig, y: int):\n    return SCALE_TABLE[y]\n"
           "def g(cfg: 'ExperimentConfig | None'):\n    return cfg\n")
    found = experiment_config_uses(src)
    assert any(s.startswith("f(x: ExperimentConfig)") for s in found)
    assert any("SCALE_TABLE" in s for s in found) and any(s.startswith("g(cfg") for s in found)


def test_the_package_never_imports_the_docs_writer():
    """The repository's pages are written by ``scripts/make_docs.py``, outside the package:
    no module of ``iida_lite`` imports ``scripts`` (an installed wheel has no pages)."""
    offenders = []
    for path in SOURCES:
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            offenders += [f"{module_name(path)}:{node.lineno}" for n in names
                          if n == "scripts" or n.startswith("scripts.")]
    assert not offenders, offenders
    assert (PKG.parent / "scripts" / "make_docs.py").is_file()
