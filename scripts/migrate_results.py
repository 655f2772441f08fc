"""Rewrite results files in their kind's current version, checking that nothing changed.

    python scripts/migrate_results.py data/results/table2-robot_slide-cpu.json ...

Each file is read through its kind (``results_file.load_any``: older versions migrate on
read), written back in the current version (Table II: its trials to the column table beside
the JSON), read again and compared with the first reading; a file whose content would change
is left as it was and the script fails. Run once per format change (#33 moved Table II's
trials out of the JSON: 4.7 MB to a small JSON and an npz).
"""

from __future__ import annotations

import sys
from pathlib import Path

import iida_lite.experiments  # noqa: F401  (registers every results kind)
from iida_lite.experiments.results_file import KINDS, load_any
from iida_lite.io import read_json


def main(paths: list[str]) -> int:
    for name in paths:
        path = Path(name)
        before_bytes = path.stat().st_size
        kind = KINDS[read_json(path, "results")["format"]]
        before = load_any(path)
        backup = path.read_bytes()
        kind.save(path, before)
        after = kind.load(path)
        if after != before:
            path.write_bytes(backup)
            print(f"{path}: content would change; left as it was", file=sys.stderr)
            return 1
        sizes = [path.stat().st_size]
        if kind.records:
            sizes.append(kind.table_path(path).stat().st_size)
        print(f"{path}: version {after['version']}, {before_bytes / 1e6:.2f} MB -> "
              + " + ".join(f"{s / 1e6:.2f} MB" for s in sizes))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
