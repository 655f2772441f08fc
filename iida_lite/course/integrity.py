"""What keeps a graded run honest: the seal checked around every graded verdict, the refusal of
the reference answers, and the audit of the cells a student wrote.

A graded notebook runs the student's code and the checks in one kernel, so the kernel could in
principle forge anything. Three layers make the known tricks fail and leave a trace:

* **The seal** (``seal``), checked by ``check`` and ``hidden_check`` in grading mode before and
  after every verdict: every function and class of the grading code (``TRUSTED``) must be the
  one compiled from its file on disk, every name those modules import must still be what it
  was imported from, ``sys.modules`` must hold the real modules, no profiler or tracer may be
  installed, and no function written in the notebook may sit inside numpy, torch or builtins.
  A replaced ``evaluate``, ``record`` or ``close``, a patched ``np.allclose`` or a fake module
  raises ``TamperError``: the locked cell errors and scores zero under both graders.
* **The reference answers are refused** (``reference_match``): an answer whose code is the code
  of a reference answer (imported, or its source executed under another name) raises
  ``TamperError`` when a submission is graded.
* **The audit** (``audit_cells``) reads the code cells a student added or changed (never the
  course's own cells) and names every construct no exercise needs and every trick needs:
  imports of the grading code or the references, rebinding an attribute of an imported module,
  frame and namespace introspection, ``exec``/``eval``/``compile``/``__import__``, ``atexit``,
  ``ctypes``, ``gc``, ``importlib``, ``builtins``, environment writes, reading files, and
  mentions of the grading switches. ``course grade`` and the nbgrader plugin score a notebook
  with any finding zero and flag it with the reasons.

What a determined student could still do is said in ``docs/teaching.md`` ("Security").
"""

from __future__ import annotations

import ast
import builtins
import functools
import sys
import types
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from iida_lite.course.registry import _CHECKS

PACKAGE_DIR = Path(__file__).resolve().parent.parent  # .../iida_lite
#: the grading path: the checks, their tools, the verdicts and the points
TRUSTED = ("iida_lite.checks", "iida_lite.course", "iida_lite.course.assignments",
           "iida_lite.course.grading", "iida_lite.course.integrity", "iida_lite.course.registry",
           "iida_lite.course.exercise_kit", "iida_lite.course.exercises",
           "iida_lite.course.exercises_data", "iida_lite.course.exercises_models",
           "iida_lite.course.exercises_analysis")
#: libraries the checks compute with: no notebook-defined function may hide inside them
LIBRARIES = ("numpy", "numpy.linalg", "numpy.random", "torch", "torch.nn", "torch.nn.functional",
             "torch.linalg", "math", "functools", "inspect", "secrets", "mujoco")


class TamperError(AssertionError):
    """The grading code, a library it computes with, or the answer is not what it claims to be:
    the verdict cannot be trusted, so it scores zero and the notebook is flagged."""


# --------------------------------------------------------------------------- the seal
def _fingerprint(code: types.CodeType) -> tuple:
    """What a code object computes (its bytecode, names and constants, nested code included),
    without its file name or line numbers."""
    consts = tuple(_fingerprint(c) if isinstance(c, types.CodeType) else (type(c).__name__,
                                                                          repr(c))
                   for c in code.co_consts)
    return code.co_code, code.co_names, code.co_varnames, code.co_freevars, consts


_FILES: dict[tuple, Any] = {}


def _cached(kind: str, path: Path, make) -> Any:
    """``make(path)``, remembered while the file keeps its size and modification time."""
    st = path.stat()
    key = (kind, str(path), st.st_mtime_ns, st.st_size)
    if key not in _FILES:
        _FILES[key] = make(path)
    return _FILES[key]


def _compiled(path: Path) -> dict[str, tuple]:
    """``{qualified name: fingerprint}`` of every function and method compiled from ``path``."""
    return _cached("code", path, _compile_prints)


def _compile_prints(path: Path) -> dict[str, tuple]:
    out: dict[str, tuple] = {}
    stack = [compile(path.read_bytes(), str(path), "exec")]
    while stack:
        code = stack.pop()
        for c in code.co_consts:
            if isinstance(c, types.CodeType):
                out[c.co_qualname] = _fingerprint(c)
                stack.append(c)
    return out


def _module_file(name: str) -> Path:
    rel = Path(*name.split(".")[1:])
    return PACKAGE_DIR / rel / "__init__.py" if (PACKAGE_DIR / rel).is_dir() \
        else PACKAGE_DIR / rel.with_suffix(".py")


def _imports(path: Path) -> list[tuple[str, str, str | None]]:
    """``(bound name, module, attribute or None)`` of the top-level imports of ``path``."""
    return _cached("imports", path, _parse_imports)


def _parse_imports(path: Path) -> list[tuple[str, str, str | None]]:
    out = []
    for node in ast.parse(path.read_bytes()).body:
        if isinstance(node, ast.Import):
            out += [(a.asname or a.name.split(".")[0], a.asname and a.name or a.name.split(".")[0],
                     None) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                and node.module != "__future__":
            out += [(a.asname or a.name, node.module, a.name) for a in node.names]
    return out


def _functions(value: Any) -> list[types.FunctionType]:
    if isinstance(value, types.FunctionType):
        return [value]
    if isinstance(value, type):
        found = []
        for v in vars(value).values():
            v = v.__func__ if isinstance(v, staticmethod | classmethod) else v
            if isinstance(v, property):
                found += [f for f in (v.fget, v.fset) if isinstance(f, types.FunctionType)]
            elif isinstance(v, types.FunctionType):
                found.append(v)
        return found
    return []


def _problems_of_module(name: str, compiled: dict[str, dict[str, tuple]]) -> list[str]:
    mod = sys.modules.get(name)
    path = _module_file(name)
    if mod is None:
        return []  # not imported in this kernel: nothing of it can run
    if type(mod) is not types.ModuleType or Path(getattr(mod, "__file__", "") or "").resolve() \
            != path:
        return [f"sys.modules[{name!r}] is not the installed module {path}"]
    found = []
    for bound, source, attr in _imports(path):
        origin = sys.modules.get(source)
        if origin is None or bound not in vars(mod):
            continue
        want = origin if attr is None else getattr(origin, attr, None)
        if want is not None and vars(mod)[bound] is not want:
            found.append(f"{name}.{bound} is no longer {source}" + (f".{attr}" if attr else ""))
    for key, value in list(vars(mod).items()):
        for fn in _functions(value):
            file = fn.__code__.co_filename
            if not isinstance(value, types.FunctionType) and file == "<string>":
                continue  # a method a decorator made from a string (dataclass's __init__)
            if _notebook_code(file):
                found.append(f"{name}.{key} is code written in the notebook")
                continue
            owner = getattr(fn, "__module__", "") or ""
            if not owner.startswith("iida_lite.") or _real(file) != str(_module_file(owner)):
                continue  # a decorator's wrapper from an installed library
            if owner not in compiled:
                compiled[owner] = _compiled(_module_file(owner))
            if compiled[owner].get(fn.__code__.co_qualname) != _fingerprint(fn.__code__):
                found.append(f"{name}.{key} is not the installed code of {owner}")
    return found


_REAL: dict[str, str] = {}


def _real(file: str) -> str:
    if file not in _REAL:
        _REAL[file] = str(Path(file).resolve())
    return _REAL[file]


def _notebook_code(file: str) -> bool:
    """True for code compiled from a notebook cell or a string, not from a file of an installed
    package or the standard library."""
    if file.startswith("<frozen "):
        return False  # the standard library's frozen modules
    if file.startswith("<") or "ipykernel_" in file:
        return True
    roots = [_real(p) for p in sys.path if p and _real(p) != _real(".")] + [
        sys.prefix, sys.base_prefix, str(PACKAGE_DIR)]
    return not _real(file).startswith(tuple(roots))


def seal_problems() -> list[str]:
    """Everything the seal finds wrong in this interpreter (``[]`` when the grading code, the
    libraries it computes with and the interpreter's hooks are as installed)."""
    found = []
    if sys.getprofile() is not None:
        found.append("a profiler hook is installed (sys.setprofile)")
    if sys.gettrace() is not None:
        found.append("a trace hook is installed (sys.settrace)")
    compiled: dict[str, dict[str, tuple]] = {}
    for name in TRUSTED:
        found += _problems_of_module(name, compiled)
    for exercise, fn in _CHECKS.items():
        owner = getattr(fn, "__module__", "")
        if owner not in TRUSTED or not isinstance(fn, types.FunctionType):
            found.append(f"the check of {exercise!r} was replaced")
            continue
        if owner not in compiled:
            compiled[owner] = _compiled(_module_file(owner))
        if _real(fn.__code__.co_filename) != str(_module_file(owner)) or compiled[owner].get(
                fn.__code__.co_qualname) != _fingerprint(fn.__code__):
            found.append(f"the check of {exercise!r} is not the installed code")
    for lib in LIBRARIES:
        mod = sys.modules.get(lib)
        for key, value in (vars(mod).items() if isinstance(mod, types.ModuleType) else ()):
            if isinstance(value, types.FunctionType) and _notebook_code(
                    value.__code__.co_filename):
                found.append(f"{lib}.{key} is a function written in the notebook")
    for key, value in vars(builtins).items():
        if isinstance(value, types.FunctionType) and _notebook_code(
                    value.__code__.co_filename):
            found.append(f"builtins.{key} is a function written in the notebook")
    return found


def seal() -> None:
    """Raise ``TamperError`` naming what was changed, unless ``seal_problems`` finds nothing."""
    found = seal_problems()
    if found:
        raise TamperError("flagged: the grading code was changed at run time ("
                          + "; ".join(sorted(set(found))[:4]) + "): this verdict scores zero")


# --------------------------------------------------------------------------- the references
def _reference_prints(solutions: types.ModuleType) -> dict[tuple, str]:
    prints = {}
    for key, value in vars(solutions).items():
        if getattr(value, "__module__", None) == solutions.__name__ or (
                isinstance(value, type) and value.__module__ == solutions.__name__):
            for fn in _functions(value):
                prints[_fingerprint(fn.__code__)] = key
    return prints


def reference_match(answer: Any, solutions: types.ModuleType | None) -> str | None:
    """The reference answer that ``answer`` is (by module, or by code: a reference's source
    executed under another name counts), or None; ``solutions`` None means no reference is
    installed here (a student copy)."""
    target = answer
    while isinstance(target, functools.partial):
        target = target.func  # functools.partial
    if solutions is None:
        return None
    if getattr(target, "__module__", None) == solutions.__name__:
        return getattr(target, "__qualname__", repr(target))
    prints = _reference_prints(solutions)
    for fn in _functions(target):
        if _fingerprint(fn.__code__) in prints:
            return prints[_fingerprint(fn.__code__)]
    return None


# --------------------------------------------------------------------------- the audit
#: names that no exercise needs and that every known trick uses
_BANNED_MODULES = ("atexit", "ctypes", "gc", "importlib", "builtins", "nbformat", "nbclient",
                   "pickle", "marshal", "dill", "cloudpickle", "subprocess", "glob", "shutil")
_BANNED_CALLS = ("exec", "eval", "compile", "__import__", "globals", "vars", "open",
                 "breakpoint", "setattr", "delattr", "get_ipython")
_BANNED_ATTRS = ("__globals__", "__code__", "__closure__", "__defaults__", "__kwdefaults__",
                 "__dict__", "__subclasses__", "__builtins__", "__loader__", "__spec__",
                 "f_globals", "f_locals", "f_back", "f_builtins", "tb_frame", "gi_frame",
                 "_getframe", "currentframe", "setprofile", "settrace", "putenv", "unsetenv",
                 "read_text", "read_bytes", "write_text", "write_bytes", "popen")
#: attributes banned on one module only (``torch.stack`` and ``self.modules()`` are fine)
_BANNED_QUALIFIED = {("sys", "modules"), ("inspect", "stack"), ("os", "environ"),
                     ("os", "system")}
_BANNED_TEXT = ("IIDA_GRADE", "NBGRADER", "HIDDEN_SEED", "_hidden_tests")
_GRADING_MODULES = ("iida_lite.course.grading", "iida_lite.course.integrity",
                    "iida_lite.course.registry",
                    "iida_lite.course.exercise_kit", "iida_lite.course.exercises",
                    "iida_lite.course.exercises_data", "iida_lite.course.exercises_models",
                    "iida_lite.course.exercises_analysis", "iida_lite.course.assignments",
                    "iida_lite.course.export", "iida_lite.course.solutions",
                    "iida_lite.course.nbgrader_plugin")


def _import_problems(node: ast.AST) -> list[str]:
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    elif isinstance(node, ast.ImportFrom):
        base = node.module or ""
        names = [base] + [f"{base}.{a.name}" for a in node.names if a.name != "check"]
        if base == "iida_lite.course":
            names = [f"{base}.{a.name}" for a in node.names]
    else:
        return []
    found = []
    for n in names:
        if n.split(".")[0] in _BANNED_MODULES:
            found.append(f"imports {n}")
        elif any(n == m or n.startswith(m + ".") for m in _GRADING_MODULES):
            found.append(f"imports the grading code ({n})")
    return found


def audit_source(source: str, module_names: Iterable[str] = ()) -> list[str]:
    """What one cell's code does that no exercise needs (see the module docstring); ``[]`` for
    an honest cell. ``module_names``: names bound to imported modules elsewhere in the notebook
    (rebinding one of their attributes is flagged)."""
    try:
        tree = ast.parse(source)
    except SyntaxError:
        return []  # it cannot run either; the cell's own error costs its points
    modules = set(module_names) | _module_names(tree)
    found: list[str] = []
    for node in ast.walk(tree):
        found += _import_problems(node)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                and node.func.id in _BANNED_CALLS and not (
                    node.func.id in ("setattr", "delattr") and node.args
                    and isinstance(node.args[0], ast.Name) and node.args[0].id == "self"):
            found.append(f"calls {node.func.id}()")
        elif isinstance(node, ast.Attribute) and (node.attr in _BANNED_ATTRS or (
                isinstance(node.value, ast.Name)
                and (node.value.id, node.attr) in _BANNED_QUALIFIED)):
            found.append(f"uses .{node.attr}")
        elif isinstance(node, ast.Name) and node.id in ("__builtins__", "builtins"):
            found.append(f"uses {node.id}")
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and any(
                t in node.value for t in _BANNED_TEXT):
            found.append(f"mentions {next(t for t in _BANNED_TEXT if t in node.value)!r}")
    found += _rebinds(tree, modules)
    return list(dict.fromkeys(found))


def _rebinds(tree: ast.AST, modules: set[str]) -> list[str]:
    """Assignments (and deletions) of an attribute or item of an imported module's name, e.g.
    ``grading.evaluate = fake`` or ``np.allclose = ...``; a function's own local of the same
    name (``data.qpos[:] = state`` with ``data = MjData(model)``) is not a module."""
    found: list[str] = []

    def locals_of(fn: ast.AST) -> set[str]:
        args = fn.args
        names = {a.arg for a in args.args + args.kwonlyargs + args.posonlyargs}
        names |= {a.arg for a in (args.vararg, args.kwarg) if a is not None}
        for node in ast.walk(fn):
            if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                names.add(node.id)
        return names

    def visit(node: ast.AST, shadowed: set[str]) -> None:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            shadowed = shadowed | locals_of(node)
        targets = node.targets if isinstance(node, ast.Assign | ast.Delete) else [
            node.target] if isinstance(node, ast.AugAssign | ast.AnnAssign) else []
        for t in targets:
            base = t
            while isinstance(base, ast.Attribute | ast.Subscript):
                base = base.value
            if t is not base and isinstance(base, ast.Name) and base.id in modules \
                    and base.id not in shadowed:
                found.append(f"changes {ast.unparse(t)} of an imported module")
        for child in ast.iter_child_nodes(node):
            visit(child, shadowed)

    visit(tree, set())
    return found


def _module_names(tree: ast.AST) -> set[str]:
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.asname or a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            names |= {a.asname or a.name for a in node.names}
    return names


def audit_cells(student_sources: Iterable[str], release_sources: Iterable[str]) -> list[str]:
    """Findings in the code cells a student added or changed: ``student_sources`` are the
    submission's code cells, ``release_sources`` those of the notebook as handed out."""
    handed = {s.strip() for s in release_sources}
    every = list(student_sources)
    modules = set()
    for s in list(handed) + every:
        try:
            modules |= _module_names(ast.parse(s))
        except SyntaxError:
            pass
    modules.discard("check")
    found = []
    for k, source in enumerate(every):
        if source.strip() in handed:
            continue
        found += [f"code cell {k + 1}: {f}" for f in audit_source(source, modules)]
    return list(dict.fromkeys(found))
