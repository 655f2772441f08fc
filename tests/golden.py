"""Golden results: a smoke study's results must stay bit-identical across refactors.

``check_golden(name, res)`` compares the *content* of a results dict (every field but the
header: format, version, command, config, library versions, times) with
``tests/golden/<name>.json``, recorded by the code before a refactor
(``IIDA_RECORD_GOLDEN=1 pytest ...`` writes the file instead of comparing, and the test then
fails so that a recording is never mistaken for a pass). A refactor of how results are stored
(one results-file type, a compact trials table) or how a study is configured must leave these
numbers as they were, float for float.

Floats agree bit for bit only on the same CPU kind and library versions (torch's CPU kernels
differ between AVX2 and AVX-512); the golden file records that platform, and on another the
comparison falls back to ``rtol=1e-4`` (booleans and strings still exactly) and says so.
"""

from __future__ import annotations

import json
import math
import os
import warnings
from pathlib import Path
from typing import Any

import numpy as np

GOLDEN = Path(__file__).parent / "golden"
HEADER = frozenset({"format", "version", "config", "versions", "extended", "note"})
VOLATILE = frozenset({"wall_time_s", "command", "created", "updated", "time", "torch_threads",
                      "session_seconds"})
"""Fields left out at every level: they differ between any two runs of the same code."""


def platform() -> dict[str, Any]:
    """What bit-identical floats depend on: library versions, torch's CPU kernels, threads."""
    import mujoco
    import torch
    return {"torch": torch.__version__, "mujoco": mujoco.__version__,
            "numpy": np.__version__, "cpu": torch.backends.cpu.get_cpu_capability(),
            "torch_threads": torch.get_num_threads()}


def content(obj: Any, top: bool = True) -> Any:
    """``obj`` as plain JSON values, without header fields (at the top) and without any
    ``VOLATILE`` field (at every level)."""
    if isinstance(obj, dict):
        return {str(k): content(v, False) for k, v in obj.items()
                if not (top and k in HEADER) and k not in VOLATILE}
    if isinstance(obj, (list, tuple)):
        return [content(v, False) for v in obj]
    if isinstance(obj, np.ndarray):
        return content(obj.tolist(), False)
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _close(a: Any, b: Any, where: str) -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            return [f"{where}: keys {sorted(set(a) ^ set(b))} differ"]
        return [m for k in a for m in _close(a[k], b[k], f"{where}.{k}")]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} items against {len(b)}"]
        pairs = enumerate(zip(a, b, strict=True))
        return [m for i, (x, y) in pairs for m in _close(x, y, f"{where}[{i}]")]
    if (isinstance(a, float) and not isinstance(b, bool) and isinstance(b, (int, float))
            and not isinstance(a, bool)):
        same = (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=1e-4,
                                                                 abs_tol=1e-9)
        return [] if same else [f"{where}: {a!r} against {b!r}"]
    return [] if (type(a) is type(b) and a == b) else [f"{where}: {a!r} against {b!r}"]


def check_golden(name: str, res: dict[str, Any]) -> None:
    """Assert that ``res``'s content equals the golden ``name``: bit for bit on the recorded
    platform, to ``rtol=1e-4`` elsewhere (with a warning that says which)."""
    path = GOLDEN / f"{name}.json"
    now = json.loads(json.dumps(content(res)))  # exactly what a JSON file would hold
    if os.environ.get("IIDA_RECORD_GOLDEN") == "1":
        GOLDEN.mkdir(exist_ok=True)
        path.write_text(json.dumps({"platform": platform(), "content": now}, indent=1) + "\n")
        raise AssertionError(f"recorded {path}; rerun without IIDA_RECORD_GOLDEN to compare")
    assert path.exists(), f"no golden file {path} (record it with IIDA_RECORD_GOLDEN=1)"
    gold = json.loads(path.read_text())
    if gold["platform"] == platform():
        assert now == gold["content"], (
            f"{name}: results differ from the golden ones recorded on this platform: "
            f"{_close(now, gold['content'], name)[:5]}")
        return
    warnings.warn(f"{name}: platform {platform()} is not the golden file's "
                  f"{gold['platform']}; comparing floats to rtol=1e-4, not bit for bit",
                  stacklevel=2)
    diffs = _close(now, gold["content"], name)
    assert not diffs, f"{name}: results differ from the golden ones: {diffs[:5]}"
