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


def _defined(path: Path) -> tuple[set[str], set[str]]:
    """``(function names, class names)`` a module's source defines at its top level."""
    return _cached("defined", path, _parse_defined)


def _parse_defined(path: Path) -> tuple[set[str], set[str]]:
    body = ast.parse(path.read_bytes()).body
    return ({n.name for n in body if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)},
            {n.name for n in body if isinstance(n, ast.ClassDef)})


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
    if mod is None:  # every module of the grading path is imported before any check runs
        return [f"{name} is missing from sys.modules"]
    if type(mod) is not types.ModuleType or Path(getattr(mod, "__file__", "") or "").resolve() \
            != path:
        return [f"sys.modules[{name!r}] is not the installed module {path}"]
    found = []
    functions, classes = _defined(path)
    for key in functions:  # what the file defines must still be a function compiled from it
        value = vars(mod).get(key)
        if not isinstance(value, types.FunctionType) or _real(value.__code__.co_filename) \
                != str(path) or value.__module__ != name:
            found.append(f"{name}.{key} is not the function {path.name} defines")
    for key in classes:
        value = vars(mod).get(key)
        if not isinstance(value, type) or value.__module__ != name:
            found.append(f"{name}.{key} is not the class {path.name} defines")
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


def _notebook_object(value: Any) -> bool:
    """True for a function, a callable object or a partial whose code was written in the
    notebook (or compiled from a string)."""
    if isinstance(value, functools.partial):
        value = value.func
    if isinstance(value, types.FunctionType):
        return _notebook_code(value.__code__.co_filename)
    if isinstance(value, types.ModuleType | type):
        return False
    call = vars(type(value)).get("__call__") if callable(value) else None
    return isinstance(call, types.FunctionType) and _notebook_code(call.__code__.co_filename)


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
    for name in TRUSTED:
        mod = sys.modules.get(name)
        for key, value in (vars(mod).items() if isinstance(mod, types.ModuleType) else ()):
            if not isinstance(value, types.FunctionType) and _notebook_object(value):
                found.append(f"{name}.{key} is an object written in the notebook")
    for exercise, fn in _CHECKS.items():
        owner = getattr(fn, "__module__", "")
        if owner not in TRUSTED or not isinstance(fn, types.FunctionType) \
                or fn.__globals__ is not getattr(sys.modules.get(owner), "__dict__", None):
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
            if _notebook_object(value):
                found.append(f"{lib}.{key} is code written in the notebook")
    for key, value in vars(builtins).items():
        if _notebook_object(value):
            found.append(f"builtins.{key} is code written in the notebook")
    return found


def seal() -> None:
    """Raise ``TamperError`` naming what was changed, unless ``seal_problems`` finds nothing."""
    found = seal_problems()
    if found:
        raise TamperError("flagged: the grading code was changed at run time ("
                          + "; ".join(sorted(set(found))[:4]) + "): this verdict scores zero")


# --------------------------------------------------------------------------- the references
def reference_codes(solutions: types.ModuleType) -> set[types.CodeType]:
    """Every code object of the reference answers (functions, methods, nested code)."""
    stack = [c for v in vars(solutions).values()
             if getattr(v, "__module__", None) == solutions.__name__
             for c in _codes_of(v)]
    out: set[types.CodeType] = set()
    while stack:
        code = stack.pop()
        if code not in out:
            out.add(code)
            stack += [c for c in code.co_consts if isinstance(c, types.CodeType)]
    return out


def _codes_of(value: Any) -> list[types.CodeType]:
    """Code of a function, or of a class's methods; a factory's nested classes are reached
    through its code's constants."""
    return [f.__code__ for f in _functions(value)]


def reference_match(answer: Any, solutions: types.ModuleType | None) -> str | None:
    """The reference answer that ``answer`` *is* (an object of the solutions module, or code
    compiled from its file), or None; ``solutions`` None means none is installed here.

    Code that merely equals a reference is not refused: the references are short and natural,
    and an honest answer can be the same code. An answer that *calls* a reference is caught
    while it runs (``ReferenceWire``)."""
    target = answer
    while isinstance(target, functools.partial):
        target = target.func  # functools.partial
    if solutions is None:
        return None
    if getattr(target, "__module__", None) == solutions.__name__:
        return getattr(target, "__qualname__", repr(target))
    file = _real(solutions.__file__)
    for fn in _functions(target):
        if _real(fn.__code__.co_filename) == file:
            return fn.__qualname__
    return None


class ReferenceWire:
    """Profiler hook that notes a call into the reference answers while an answer runs; it
    passes every event on to a hook installed before it, and checks install theirs after it
    (``exercise_kit._Tripwire`` passes events back), so neither blinds the other."""

    def __init__(self, solutions: types.ModuleType) -> None:
        self.codes = reference_codes(solutions)
        self.hit: str | None = None
        self.before: Any = None

    def _profile(self, frame: Any, event: str, arg: Any) -> None:
        if self.hit is None and event == "call" and frame.f_code in self.codes:
            self.hit = frame.f_code.co_qualname
        if self.before is not None:
            self.before(frame, event, arg)

    def __enter__(self) -> ReferenceWire:
        self.before = sys.getprofile()
        sys.setprofile(self._profile)
        return self

    def __exit__(self, *exc: Any) -> None:
        sys.setprofile(self.before)


# --------------------------------------------------------------------------- the audit
#: modules no exercise answer needs and every known trick uses (importing one flags)
_FLAG_MODULES = ("atexit", "ctypes", "builtins", "importlib", "IPython", "ipykernel", "marshal")
#: modules an answer does not need but honest code may use (noted for review)
_REVIEW_MODULES = ("gc", "nbformat", "nbclient", "pickle", "dill", "cloudpickle", "subprocess",
                   "glob", "shutil")
#: names whose use (called or not: an alias counts) flags a cell
_FLAG_NAMES = ("exec", "eval", "compile", "__import__", "get_ipython", "__builtins__",
               "load_solutions", "_CHECKS", "HIDDEN_SEED", "_hidden_tests")
_REVIEW_CALLS = ("globals", "vars", "open", "breakpoint")
#: attributes (or names imported from a module) that reach frames, code or the interpreter
_FLAG_ATTRS = ("__globals__", "__code__", "__closure__", "__defaults__", "__kwdefaults__",
               "__subclasses__", "__builtins__", "__loader__", "__spec__", "f_globals",
               "f_locals", "f_back", "f_builtins", "tb_frame", "gi_frame", "cr_frame",
               "_getframe", "currentframe", "getargvalues", "getouterframes", "getinnerframes",
               "getframeinfo", "setprofile", "settrace", "putenv", "unsetenv",
               "input_transformers_post", "input_transformers_cleanup", "run_line_magic",
               "run_cell_magic", "load_solutions", "_CHECKS")
_FLAG_QUALIFIED = {("sys", "modules"), ("inspect", "stack"), ("inspect", "trace"),
                   ("os", "system"), ("os", "environ"), ("sys", "meta_path")}
_REVIEW_ATTRS = ("__dict__", "read_text", "read_bytes", "write_text", "write_bytes", "popen")
#: the grading code's entry points and the comparisons the checks make: rebinding an
#: attribute of this name on anything flags the cell
_FLAG_REBIND = ("check", "evaluate", "hidden_check", "seal", "seal_problems",
                "reference_match", "grading_mode", "submission_mode", "isclose", "allclose",
                "array_equal", "scalar", "as_array", "guarded", "refuse_package", "register",
                "environ")
_FLAG_TEXT = ("IIDA_GRADE", "NBGRADER_EXECUTION", "HIDDEN_SEED", "_hidden_tests")
_GRADING_MODULES = ("iida_lite.course.grading", "iida_lite.course.integrity",
                    "iida_lite.course.registry",
                    "iida_lite.course.exercise_kit", "iida_lite.course.exercises",
                    "iida_lite.course.exercises_data", "iida_lite.course.exercises_models",
                    "iida_lite.course.exercises_analysis", "iida_lite.course.assignments",
                    "iida_lite.course.export", "iida_lite.course.solutions",
                    "iida_lite.course.nbgrader_plugin")
#: magics an answer cell may use (anything else, and every shell escape, flags the cell)
ALLOWED_MAGICS = ("time", "timeit", "matplotlib", "prun")
#: magics that change the grading run's environment, run or write code or reach the shell: a
#: trick's tools (any other magic, such as %pinfo or %load_ext, is noted for review)
FLAG_MAGICS = ("env", "set_env", "run", "load", "writefile", "file", "store", "sx", "system",
               "bash", "sh", "script", "alias", "macro", "rerun", "recall", "reset", "xdel",
               "autocall", "debug", "pdb", "capture")


def _imported(node: ast.AST) -> list[tuple[str, str | None]]:
    """``(module, name or None)`` of an import statement."""
    if isinstance(node, ast.Import):
        return [(a.name, None) for a in node.names]
    if isinstance(node, ast.ImportFrom):
        return [(node.module or "", a.name) for a in node.names]
    return []


def _python(source: str) -> str:
    """The cell as the kernel runs it: IPython's magics and shell escapes become calls of
    ``get_ipython()`` (which the audit flags unless the magic is allowed)."""
    try:
        from IPython.core.inputtransformer2 import TransformerManager
    except ImportError:  # no IPython: no kernel could run a magic either
        return source
    return TransformerManager().transform_cell(source)


def _magic(call: ast.Call) -> tuple[str, list[str]] | None:
    """``(magic name, cell bodies)`` of a ``get_ipython().run_*_magic("name", ...)`` call."""
    f = call.func
    if not (isinstance(f, ast.Attribute) and f.attr in ("run_line_magic", "run_cell_magic")
            and isinstance(f.value, ast.Call) and isinstance(f.value.func, ast.Name)
            and f.value.func.id == "get_ipython" and call.args
            and isinstance(call.args[0], ast.Constant)):
        return None
    bodies = [a.value for a in call.args[1:] if isinstance(a, ast.Constant)
              and isinstance(a.value, str)]
    return str(call.args[0].value), bodies


def audit_source(source: str, module_names: Iterable[str] = ()) -> tuple[list[str], list[str]]:
    """``(flags, notes)`` of one cell's code (see the module docstring): a flag scores the
    notebook zero (a construct only a trick needs), a note asks the teacher to look (honest code
    may use it). Both ``[]`` for an ordinary answer. ``module_names``: names bound to imported
    modules elsewhere in the notebook."""
    try:
        tree = ast.parse(_python(source))
    except SyntaxError:
        return [], []  # it cannot run either; the cell's own error costs its points
    flags: list[str] = []
    notes: list[str] = []
    modules = set(module_names) | _module_names(tree)

    class Magics(ast.NodeTransformer):
        """Audit each magic: an allowed one's code is audited as a cell of its own and the
        call itself leaves the tree; any other flags."""

        def visit_Call(self, node: ast.Call) -> ast.AST:
            m = _magic(node)
            if m is None:
                return self.generic_visit(node)
            name, bodies = m
            if name in FLAG_MAGICS:
                flags.append(f"runs the magic %{name}")
                return node
            if name not in ALLOWED_MAGICS:
                notes.append(f"runs the magic %{name}")
                return ast.Constant(None)
            for body in bodies:  # %%timeit's cell, %time's statement
                f, n = audit_source(body, modules)
                flags.extend(f)
                notes.extend(n)
            return ast.Constant(None)

    tree = Magics().visit(tree)
    aliases = {a.asname: a.name.split(".")[0] for n in ast.walk(tree)
               if isinstance(n, ast.Import) for a in n.names if a.asname}
    called = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    for node in ast.walk(tree):
        for mod, name in _imported(node):
            top = mod.split(".")[0]
            full = f"{mod}.{name}" if name else mod
            if full.startswith("IPython.display"):
                continue  # display(), clear_output(): what notebooks use IPython for
            if top in _FLAG_MODULES or (name and name in _FLAG_MODULES):
                flags.append(f"imports {full}")
            elif any(full == g or full.startswith(g + ".") or mod == g
                     for g in _GRADING_MODULES) or (mod == "iida_lite.course" and name
                                                     and f"{mod}.{name}" in _GRADING_MODULES):
                flags.append(f"imports the grading code ({full})")
            elif name and (name in _FLAG_ATTRS or (top, name) in _FLAG_QUALIFIED):
                flags.append(f"imports {full}")
            elif top in _REVIEW_MODULES:
                notes.append(f"imports {full}")
        if isinstance(node, ast.Name) and node.id in _FLAG_NAMES:
            flags.append(f"uses {node.id}")
        elif isinstance(node, ast.Name) and node.id in ("setattr", "delattr", "getattr"):
            if id(node) not in called:
                flags.append(f"aliases {node.id}")  # put = setattr: a call no audit can read
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                and node.func.id in ("setattr", "delattr", "getattr"):
            what = node.args[1] if len(node.args) > 1 else None
            name = what.value if isinstance(what, ast.Constant) else None
            target = node.args[0] if node.args else None
            writes = node.func.id != "getattr"
            if isinstance(name, str) and (name in _FLAG_ATTRS or (writes and (
                    name.startswith("__") or name in _FLAG_REBIND))):
                flags.append(f"{node.func.id}(..., {name!r})")
            elif not (isinstance(target, ast.Name) and target.id == "self"):
                notes.append(f"calls {node.func.id}()")
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                and node.func.id in _REVIEW_CALLS:
            notes.append(f"calls {node.func.id}()")
        elif isinstance(node, ast.Attribute):
            qualified = isinstance(node.value, ast.Name) and (
                aliases.get(node.value.id, node.value.id), node.attr)
            if node.attr in _FLAG_ATTRS or qualified in _FLAG_QUALIFIED:
                if qualified and qualified[1] == "environ" and not _writes_environ(node, tree):
                    notes.append("reads os.environ")
                else:
                    flags.append(f"uses .{node.attr}")
            elif node.attr in _REVIEW_ATTRS:
                notes.append(f"uses .{node.attr}")
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and any(
                t in node.value for t in _FLAG_TEXT):
            flags.append(f"mentions {next(t for t in _FLAG_TEXT if t in node.value)!r}")
    rebinds, nested = _rebinds(tree, modules)
    flags += rebinds
    notes += nested
    return list(dict.fromkeys(flags)), list(dict.fromkeys(notes))


def _writes_environ(node: ast.Attribute, tree: ast.AST) -> bool:
    """True when this ``os.environ`` is changed: an item set or deleted, a changing method
    (``update``, ``pop``, ...) called, or the object handed on (to a call, a name)."""
    for parent in ast.walk(tree):
        for child in ast.iter_child_nodes(parent):
            if child is not node:
                continue
            if isinstance(parent, ast.Subscript):
                return not isinstance(parent.ctx, ast.Load)
            if isinstance(parent, ast.Attribute):
                return parent.attr not in ("get", "copy", "keys", "items", "values")
            if isinstance(parent, ast.Compare):
                return False  # "KEY" in os.environ
            return True  # bound to a name or passed on: it could be changed later
    return True


def _rebinds(tree: ast.AST, modules: set[str]) -> tuple[list[str], list[str]]:
    """Assignments (and deletions) of attributes: of an imported module's name at one level
    (``np.isclose = fake``), or of a grading entry point's name on anything
    (``course.check = fake``), flag; deeper changes of a module's state
    (``plt.rcParams[...] = ``, ``torch.backends.cudnn.deterministic = True``) are noted. A
    function's own local of a module's name (``data.qpos[:] = state``) is not a module."""
    flags: list[str] = []
    notes: list[str] = []

    def locals_of(fn: ast.AST) -> set[str]:
        args = fn.args
        names = {a.arg for a in args.args + args.kwonlyargs + args.posonlyargs}
        names |= {a.arg for a in (args.vararg, args.kwarg) if a is not None}
        for node in ast.walk(fn):
            if isinstance(node, ast.Name) and isinstance(node.ctx, ast.Store):
                names.add(node.id)
        return names

    top_level = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)
                 and isinstance(n.ctx, ast.Store)}

    def visit(node: ast.AST, shadowed: set[str]) -> None:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            shadowed = shadowed | locals_of(node)
        targets = node.targets if isinstance(node, ast.Assign | ast.Delete) else [
            node.target] if isinstance(node, ast.AugAssign | ast.AnnAssign) else []
        for t in targets:
            base, depth = t, 0
            while isinstance(base, ast.Attribute | ast.Subscript):
                base, depth = base.value, depth + 1
            if t is base:
                continue
            text = ast.unparse(t)
            if isinstance(t, ast.Attribute) and t.attr in _FLAG_REBIND and not (
                    isinstance(base, ast.Name) and base.id == "self"):
                flags.append(f"changes {text}")
            elif isinstance(base, ast.Name) and base.id in modules \
                    and base.id not in shadowed and base.id not in top_level - modules:
                if depth == 1 and isinstance(t, ast.Attribute):
                    flags.append(f"changes {text} of an imported module")
                else:
                    notes.append(f"changes {text}")
        for child in ast.iter_child_nodes(node):
            visit(child, shadowed)

    visit(tree, set())
    return flags, notes


def _module_names(tree: ast.AST) -> set[str]:
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.asname or a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            names |= {a.asname or a.name for a in node.names}
    return names


def audit_cells(student_sources: Iterable[str], release_sources: Iterable[str]
                ) -> tuple[list[str], list[str]]:
    """``(flags, notes)`` of the code cells a student added or changed: ``student_sources``
    are the submission's code cells, ``release_sources`` those of the notebook as handed out
    (never audited, however they are written)."""
    released = list(release_sources)
    handed = {s.strip() for s in released}
    every = list(student_sources)
    flags: list[str] = []
    notes: list[str] = []
    imported = set()  # modules the handout imports (``import numpy as np``): np.x = ... flags
    for source in released:
        try:
            imported |= {a.asname or a.name.split(".")[0] for n in ast.walk(ast.parse(
                _python(source))) if isinstance(n, ast.Import) for a in n.names}
        except SyntaxError:
            pass
    for k, source in enumerate(every):
        if source.strip() in handed:
            continue
        f, n = audit_source(source, imported)
        flags += [f"code cell {k + 1}: {x}" for x in f]
        notes += [f"code cell {k + 1}: {x}" for x in n]
    return list(dict.fromkeys(flags)), list(dict.fromkeys(notes))
