"""One results-file type for every study: header, blocks, schema version, locked updates.

Every study of the course (Table I and II, the latent, ceiling, floors, stops, open-loop,
k-sweep, noise-facts and robot-latent studies) writes one JSON object that starts with the
same header (``io.file_header``: ``format``, ``version``, ``command``, ``config``, library
``versions``, ``created``) and holds the study's blocks. A ``ResultsKind`` names one such
format and does all of its file work:

* ``new(command, config, **body)``: an empty document;
* ``load(path)``: read, check that the file is of this kind and of a version it reads (older
  versions go through the kind's ``migrate``), and put its per-record tables back;
* ``save(path, doc)`` and ``update(path, change)``: write under the file's lock (many
  processes may fill one file; ``update`` re-reads it under the lock first, so nobody's block
  is lost), never half a file;
* ``resume(path, config, command, **body)``: the document at ``path`` when it holds the same
  configuration (or one ``compatible`` says may be extended), else a new one; another
  configuration is refused before any work is done (a read: the blocks a run then adds go
  through ``update``).

**Large per-record tables.** A kind with ``records="trials"`` (Table II: one record per
trial, ~6 000 of them) keeps each block's ``trials`` list out of the JSON: the records go,
column by column, into ``<stem>.<records>.npz`` beside it (float64, so every value reads back
bit for bit), and the JSON block keeps ``n_records`` and the SHA-256 of its columns, checked
on every read. Fields the kind's ``derive`` recomputes from the others (a trial's misses and
success from its ends, goal and status) are not stored where the recomputation gives them
back bit for bit; the SHA-256 of what it gave at save time is kept, so a later change of the
code or settings that derive them fails the read instead of changing the file's numbers.
The table is written before the JSON that names it, and a block's records are found by key:
for a file whose blocks are only ever added (every study's), a crash between the two writes
leaves a readable pair (the JSON's blocks, each with its own checked records).

``load_any(path)`` reads a file of any registered kind (its ``format`` picks the kind).
"""

from __future__ import annotations

import json
import struct
import zipfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from iida_lite.io import (
    atomic_path,
    digest,
    file_header,
    locked,
    read_json,
    write_json,
)

KINDS: dict[str, ResultsKind] = {}
"""Every registered kind by its ``format``."""


class ResultsFileError(ValueError):
    """A results file that does not follow its format: the message names the file, what it
    holds and what is allowed."""


@dataclass(frozen=True)
class ResultsKind:
    """One format of results file.

    Attributes:
        format, version: what the file's header says (``version``: what ``save`` writes).
        what: the study's name in messages ("Table II").
        accepts: older versions ``load`` reads too, through ``migrate``.
        migrate: ``(doc, where) -> doc`` of the current version (and checks; ``where`` names
            the file in messages); None: documents are taken as they are.
        records: the per-block list stored as a column table beside the JSON (None: none).
        derive: ``(record, config) -> {field: value}``, the record fields recomputed on load
            and never stored (only with ``records``).
    """

    format: str
    version: int
    what: str
    accepts: tuple[int, ...] = ()
    migrate: Callable[[dict[str, Any], str], dict[str, Any]] | None = None
    records: str | None = None
    derive: Callable[[dict[str, Any], dict[str, Any]], dict[str, Any]] | None = None

    def __post_init__(self) -> None:
        old = KINDS.get(self.format)
        if old is not None and _identity(old) != _identity(self):  # a module reload is fine
            raise ValueError(f"results format {self.format!r} is registered twice")
        KINDS[self.format] = self

    # ------------------------------------------------------------------ documents
    def new(self, command: str | None, config: Any, **body: Any) -> dict[str, Any]:
        """An empty document: the header (``command`` None: this process's command line) and
        ``body``."""
        return {**file_header(self.format, self.version, command, config), **body}

    def load(self, path: str | Path) -> dict[str, Any]:
        """The document at ``path``, of the current version, records restored; clear errors for
        a missing, damaged or foreign file, or records that are not what the JSON says."""
        path = Path(path)
        doc = read_json(path, self.what)
        allowed = sorted({self.version, *self.accepts})
        if not isinstance(doc, dict) or doc.get("format") != self.format:
            found = doc.get("format") if isinstance(doc, dict) else type(doc).__name__
            raise ResultsFileError(f"{path} is not an iida-lite {self.what} file (format "
                                   f"{found!r}; expected {self.format!r})")
        if doc.get("version") not in allowed:
            raise ResultsFileError(f"{path} has {self.what} version {doc.get('version')!r}; "
                                   f"this iida-lite reads versions {allowed}")
        if self.records is not None:  # records first: a migration sees the whole document
            self._restore(path, doc)
        if self.migrate is not None:
            doc = self.migrate(doc, str(path))
        doc["version"] = self.version
        return doc

    def save(self, path: str | Path, doc: dict[str, Any]) -> dict[str, Any]:
        """Write ``doc`` to ``path`` under the file's lock (records to the table beside it);
        returns ``doc``."""
        with locked(path):
            self._write(Path(path), doc)
        return doc

    def update(self, path: str | Path, change: Callable[[dict[str, Any] | None],
                                                        dict[str, Any]]) -> dict[str, Any]:
        """Under the file's lock: read ``path`` (None when it does not exist), write
        ``change(old)`` and return it as read back: many processes may add blocks to one
        file."""
        path = Path(path)
        with locked(path):
            self._write(path, change(self.load(path) if path.exists() else None))
            return self.load(path)  # as written and read back

    def resume(self, path: str | Path, config: Any, command: str | None = None,
               compatible: Callable[[Any, Any], bool] | None = None, **body: Any
               ) -> dict[str, Any]:
        """The document at ``path`` when its ``config`` equals ``config`` (or
        ``compatible(recorded, config)`` says it may be extended), a ``new`` one when there is
        no file; a file of another configuration raises ``ValueError`` (nothing is written)."""
        path = Path(path)
        if path.is_dir():
            raise IsADirectoryError(f"{path} is a folder; the {self.what} file needs a file "
                                    "name")
        if not path.exists():
            return self.new(command, config, **body)
        doc = self.load(path)
        same = compatible or (lambda old, new: old == new)
        if not same(doc["config"], config):
            raise ValueError(f"{path} holds a {self.what} of another configuration "
                             f"({doc['config']}); use another path")
        return doc

    def block_keys(self, path: str | Path) -> set[str]:
        """The keys of the blocks the file at ``path`` holds (none when there is no file), read
        from its JSON alone: a runner that only asks whether a block is done reads no records."""
        path = Path(path)
        if not path.exists():
            return set()
        doc = read_json(path, self.what)
        if not isinstance(doc, dict) or doc.get("format") != self.format:
            raise ResultsFileError(f"{path} is not an iida-lite {self.what} file")
        return set(doc.get("blocks", {}))

    # ------------------------------------------------------------------ records
    def table_path(self, path: str | Path) -> Path:
        """The column table of ``path``'s records: ``<stem>.<records>.npz`` beside it."""
        path = Path(path)
        return path.with_name(f"{path.stem}.{self.records}.npz")

    def _write(self, path: Path, doc: dict[str, Any]) -> None:
        if self.records is None:
            write_json(path, doc)
            return
        out = {**doc, "blocks": {}}
        tables: list[tuple[str, dict[str, np.ndarray]]] = []
        for key, block in doc.get("blocks", {}).items():
            block = dict(block)
            recs = block.pop(self.records, None)
            if recs is None:  # a block without records
                out["blocks"][key] = block
                continue
            order = list(dict.fromkeys(f for r in recs for f in r))
            if any(list(r) != order for r in recs):
                raise ResultsFileError(f"{path}: the {self.records} of block {key!r} do not "
                                       f"all have the fields {order} in that order")
            stored = [f for f in order if not self._derived(recs, f, doc["config"])]
            cols = {f: _array([r[f] for r in recs], path, f"{key}: {f}") for f in stored}
            derived = {f: _array([r[f] for r in recs], path, f"{key}: {f}") for f in order
                       if f not in stored}
            block.update(record_fields=order, stored_fields=stored, n_records=len(recs),
                         records_sha256=_block_digest(cols))
            if derived:  # what the recomputation gave at save time: checked on every read
                block["derived_sha256"] = _block_digest(derived)
            out["blocks"][key] = block
            tables.append((key, cols, len(recs)))
        with atomic_path(self.table_path(path)) as tmp, open(tmp, "wb") as fh:
            np.savez_compressed(fh, **_table(tables))
        write_json(path, out)

    def _derived(self, recs: list[dict[str, Any]], name: str, config: dict[str, Any]) -> bool:
        """Whether ``derive`` gives back field ``name`` of every record exactly (then it is
        not stored)."""
        if self.derive is None:
            return False
        for r in recs:
            got = self.derive(r, config)
            if name not in got or not _same(got[name], r[name]):
                return False
        return True

    def _restore(self, path: Path, doc: dict[str, Any]) -> None:
        compact = {k: b for k, b in doc.get("blocks", {}).items() if "n_records" in b}
        if not compact:
            return  # every block's records inline (version 1 files) or none
        table = self.table_path(path)
        if not table.exists():
            raise ResultsFileError(f"{path} names {len(compact)} blocks whose {self.records} "
                                   f"are stored in {table}, which does not exist; copy the "
                                   "two files together")
        try:
            with np.load(table, allow_pickle=False) as z:
                cols = {k: z[k] for k in z.files}
            keys = cols.pop("_block")
        except (OSError, ValueError, KeyError, zipfile.BadZipFile) as err:
            raise ResultsFileError(f"{table} is not a readable {self.what} table: {err}"
                                   ) from err
        for key, block in compact.items():
            rows = np.flatnonzero(keys == key)
            if len(rows) != block["n_records"]:
                raise ResultsFileError(f"{table} holds {len(rows)} {self.records} of block "
                                       f"{key!r}; {path} says {block['n_records']}")
            missing = [f for f in block["stored_fields"] if f"c_{f}" not in cols]
            if missing:
                raise ResultsFileError(f"{table} lacks the fields {missing} of block {key!r}")
            mine = {f: cols[f"c_{f}"][rows] for f in block["stored_fields"]}
            if _block_digest(mine) != block["records_sha256"]:
                raise ResultsFileError(f"the {self.records} of block {key!r} in {table} are "
                                       f"not the ones {path} recorded (their SHA-256 differs): "
                                       "the table was changed or belongs to another file")
            recs = _rows(mine, len(rows))
            if self.derive is not None:
                recs = [{**{k: _plain(v) for k, v in self.derive(r, doc["config"]).items()},
                         **r} for r in recs]  # stored wins
            derived = [f for f in block["record_fields"] if f not in block["stored_fields"]]
            if derived and _block_digest({f: _array([r[f] for r in recs], path, f)
                                          for f in derived}) != block.get("derived_sha256"):
                raise ResultsFileError(f"the recomputed fields {derived} of block {key!r} in "
                                       f"{path} differ from the ones saved: the code that "
                                       "derives them (or a setting it reads) changed since the "
                                       "file was written")
            block[self.records] = [{f: r[f] for f in block["record_fields"]} for r in recs]
            for f in ("record_fields", "stored_fields", "n_records", "records_sha256",
                      "derived_sha256"):
                block.pop(f, None)


def _identity(kind: ResultsKind) -> tuple:
    """What makes two registrations the same kind (functions by their qualified names)."""
    def name(f: Any) -> str | None:
        return None if f is None else f"{f.__module__}.{f.__qualname__}"
    return (kind.format, kind.version, kind.what, kind.accepts, kind.records,
            name(kind.migrate), name(kind.derive))


def load_any(path: str | Path) -> dict[str, Any]:
    """A results file of any registered kind (its ``format`` picks the kind): every kind
    whose module is imported (``import iida_lite.experiments`` imports them all)."""
    doc = read_json(path, "results")
    fmt = doc.get("format") if isinstance(doc, dict) else None
    if fmt not in KINDS:
        raise ResultsFileError(f"{path} is not an iida-lite results file (format {fmt!r}; "
                               f"known: {sorted(KINDS)})")
    return KINDS[fmt].load(path)


# ---------------------------------------------------------------------- column tables
_JSON_NAN = json.loads("NaN")


def _plain(v: Any) -> Any:
    """A JSON value as ``json.loads`` would give it: every NaN the ``json`` module's own NaN
    object (so that records read from either form compare equal)."""
    if isinstance(v, list):
        return [_plain(x) for x in v]
    return _JSON_NAN if isinstance(v, float) and v != v else v


def _same(a: Any, b: Any) -> bool:
    """The same bits (``-0.0`` is not ``0.0``; NaN is NaN): a derived field must give back
    exactly what was stored."""
    if isinstance(a, float) and isinstance(b, float):
        return struct.pack("<d", a) == struct.pack("<d", b) or (a != a and b != b)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def _kind(v: Any) -> str:
    if isinstance(v, bool):
        return "b"
    if isinstance(v, int):
        return "i"
    if isinstance(v, float):
        return "f"
    if isinstance(v, str):
        return "U"
    if isinstance(v, list) and all(type(x) is float for x in v):
        return f"l{len(v)}"
    raise TypeError(type(v).__name__)


def _array(values: list[Any], path: Path, name: str) -> np.ndarray:
    """One field of every record of a block as one array: booleans, int64, float64 (bit for
    bit), strings, or a float64 matrix for lists of floats of one length."""
    try:
        kinds = {_kind(v) for v in values}
    except TypeError as err:
        raise ResultsFileError(f"{path}: field {name!r} holds a {err}; a record table holds "
                               "numbers, strings, booleans and lists of floats") from err
    if len(kinds) != 1:
        raise ResultsFileError(f"{path}: field {name!r} holds values of kinds {sorted(kinds)}; "
                               "a record table needs one kind per field")
    (k,) = kinds
    if k.startswith("l"):
        return np.asarray(values, dtype=np.float64).reshape(len(values), int(k[1:]))
    return np.asarray(values, dtype={"b": bool, "i": np.int64, "f": np.float64, "U": str}[k])


def _table(blocks: list[tuple[str, dict[str, np.ndarray], int]]) -> dict[str, np.ndarray]:
    """The npz arrays of every block's ``(key, columns, number of records)``: ``_block`` (each
    row's block key) and ``c_<field>`` (rows of blocks without the field hold a filler no
    block reads)."""
    n = sum(m for _, _, m in blocks)
    out: dict[str, np.ndarray] = {
        "_block": np.asarray([k for k, _, m in blocks for _ in range(m)], dtype=str).reshape(n)}
    shapes: dict[str, tuple[np.dtype, tuple[int, ...]]] = {}
    for _, cols, _ in blocks:
        for f, col in cols.items():
            dtype, tail = shapes.get(f, (col.dtype, col.shape[1:]))
            if tail != col.shape[1:] or (dtype.kind != col.dtype.kind):
                raise ResultsFileError(f"field {f!r} has another type or length in another "
                                       "block of the same file")
            shapes[f] = (np.promote_types(dtype, col.dtype), tail)  # strings: the widest
    for f, (dtype, tail) in shapes.items():
        out[f"c_{f}"] = np.zeros((n, *tail), dtype=dtype)
    at = 0
    for _, cols, m in blocks:
        for f, col in cols.items():
            out[f"c_{f}"][at:at + m] = col
        at += m
    return out


def _block_digest(cols: Mapping[str, np.ndarray]) -> str:
    """SHA-256 of one block's columns, independent of how wide the file's string columns
    are."""
    parts: list[Any] = []
    for k in sorted(cols):
        col = cols[k]
        parts += [k, "\x1f".join(col.tolist()) if col.dtype.kind == "U" else col]
    return digest(*parts)


def _rows(cols: Mapping[str, np.ndarray], n: int) -> list[dict[str, Any]]:
    """The records of one block back from its columns, as the JSON values they were (a NaN
    is the ``json`` module's own NaN object, as ``json.loads`` gives, so that records read
    from either form compare equal)."""
    lists = {k: col.tolist() for k, col in cols.items()}  # Python floats, ints, bools, strs
    return [{k: _plain(v[i]) for k, v in lists.items()} for i in range(n)]
