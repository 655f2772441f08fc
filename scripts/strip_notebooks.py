"""Strip outputs and execution counts from the course notebooks (house rule).

    python scripts/strip_notebooks.py          # strip every notebook in notebooks/ in place
    python scripts/strip_notebooks.py --check  # exit 1 and list notebooks that need stripping

Also pins the kernelspec to ``python3``. Install it as a git pre-commit hook with
``python scripts/strip_notebooks.py --install-hook``.
"""

from __future__ import annotations

import argparse
import json
import stat
import sys
from pathlib import Path

from iida_lite.io import atomic_path

ROOT = Path(__file__).resolve().parent.parent
HOOK_MARK = "# installed by scripts/strip_notebooks.py"
KERNELSPEC = {"display_name": "Python 3", "language": "python", "name": "python3"}


def strip(nb: dict) -> dict:
    """Return the notebook without outputs, execution counts or per-run metadata."""
    for cell in nb.get("cells", []):
        if cell.get("cell_type") == "code":
            cell["outputs"] = []
            cell["execution_count"] = None
        cell.get("metadata", {}).pop("execution", None)
    meta = nb.setdefault("metadata", {})
    meta["kernelspec"] = dict(KERNELSPEC)
    meta.pop("widgets", None)
    return nb


def install_hook(hook: Path) -> int:
    """Write the pre-commit hook, unless a hook that this script did not install is there."""
    if hook.exists() and HOOK_MARK not in hook.read_text(errors="replace"):
        print(f"{hook} exists and was not installed by this script; not overwriting it. Add "
              "`python scripts/strip_notebooks.py --check` to it yourself, or remove it first.")
        return 1
    with atomic_path(hook) as tmp:
        tmp.write_text(f"#!/bin/sh\n{HOOK_MARK}\npython scripts/strip_notebooks.py --check || "
                       "{\n  echo 'run: python scripts/strip_notebooks.py'; exit 1; }\n")
        tmp.chmod(tmp.stat().st_mode | stat.S_IEXEC | stat.S_IXGRP | stat.S_IXOTH)
    print(f"installed {hook}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--check", action="store_true", help="only report, change nothing")
    parser.add_argument("--install-hook", action="store_true", help="install a pre-commit hook")
    parser.add_argument("paths", nargs="*", type=Path)
    args = parser.parse_args(argv)
    if args.install_hook:
        return install_hook(ROOT / ".git" / "hooks" / "pre-commit")
    paths = args.paths or sorted((ROOT / "notebooks").glob("*.ipynb"))
    dirty = []
    for path in paths:
        text = path.read_text()
        nb = json.loads(text)
        new = json.dumps(strip(json.loads(text)), indent=1, ensure_ascii=False) + "\n"
        if json.loads(new) != nb:
            dirty.append(path)
            if not args.check:
                with atomic_path(path) as tmp:  # a crash never leaves half a notebook
                    tmp.write_text(new)
    verb = "need stripping" if args.check else "stripped"
    for path in dirty:
        print(f"{verb}: {path}")
    return 1 if (dirty and args.check) else 0


if __name__ == "__main__":
    sys.exit(main())
