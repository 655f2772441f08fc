"""The append-only JSONL slide log, with resume (numpy-free).

One JSON object per line, in this order of appearance:

* ``header`` (the first line, once): ``format`` = ``LOG_FORMAT``, ``version``, creation time, the
  command that made the log, the robot's description, the collection config.
* ``resume``: every reopening (time, command); after a crash that cut the last line, it also
  names that line (``after_truncated_line``), the only broken line a log may contain.
* ``object``: an object's description (``ObjectInfo.to_dict()``, once per object).
* ``bounds``: an object's measured feasible velocities (once per object): with the task's
  limits in the header, they give the limits every slide of that object was validated against.
* ``intent``: written and synced *before* a slide moves anything: uuid, time, backend, object
  name and surface, the slide's index for that object, attempt, action and plan.
* ``result``: after the slide: the same uuid, status, start and end xy, commanded and achieved
  speed, duration, image names, error, metadata (true positions on the simulated arm).
* ``error``: a slide that raised (fault, detection failure): uuid and message.

Every line is flushed and ``os.fsync``-ed; the file is only ever appended to, never rewritten.
**One writer**: ``SlideLog.open`` takes an exclusive ``flock`` on the file before it reads it and
holds it until ``close``; a second writer is refused at once (``LogLockedError``). On a local
filesystem the lock is exact. On NFS, Linux emulates ``flock`` with byte-range locks, which hold
across clients when the server runs its lock manager; a share mounted ``nolock`` keeps locks
local to each client, so two machines could still both append: collect onto a local disk. A
file whose last record lost its newline (a crash between the record and its newline, or an
editor) gets the newline before anything is appended, so the next record never lands on the
same line. ``read_log`` refuses a duplicated record (an intent, result or error uuid seen twice)
and names its line.
A data set is a pure function of the log (``read_log`` then ``completed_slides``). An intent
without a result is an interrupted slide: it is not data, and the object's position is unknown,
so it is observed (or reset) again before the next slide.
"""

from __future__ import annotations

import fcntl
import json
import os
import time
import uuid as uuid_mod
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from iida_lite.robot.contract import IIDARobotError

LOG_FORMAT = "iida_lite.robot.slide_log"
"""The ``format`` of the header line: a log without it is refused as foreign."""
LOG_VERSION = 1
RECORD_TYPES = ("header", "resume", "object", "bounds", "intent", "result", "error")


class LogError(IIDARobotError, ValueError):
    """The file is not a slide log of this format, or it is corrupt (the message says where)."""


class LogLockedError(LogError):
    """Another process is writing the log (it holds the log's exclusive lock)."""


def utc_now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())


def new_uuid() -> str:
    return uuid_mod.uuid4().hex


@dataclass
class LogContents:
    """A parsed log.

    Attributes:
        header: the header record.
        records: every other complete record, in file order.
        truncated_line: 1-based number of a cut last line (skipped), or None.
    """

    header: dict[str, Any]
    records: list[dict[str, Any]] = field(default_factory=list)
    truncated_line: int | None = None

    def of_type(self, kind: str) -> list[dict[str, Any]]:
        return [r for r in self.records if r["type"] == kind]

    def objects(self) -> dict[str, dict[str, Any]]:
        """``{object name: ObjectInfo dict}``."""
        return {r["name"]: r for r in self.of_type("object")}

    def bounds(self) -> dict[str, dict[str, Any]]:
        """``{object name: bounds record}``."""
        return {r["object"]: r for r in self.of_type("bounds")}

    def completed_slides(self, statuses: tuple[str, ...] = ("ok",)) -> list[dict[str, Any]]:
        """``[{"intent": ..., "result": ...}]`` of slides whose result status is in
        ``statuses``, in file order."""
        intents = {r["uuid"]: r for r in self.of_type("intent")}
        return [{"intent": intents[r["uuid"]], "result": r} for r in self.of_type("result")
                if r["status"] in statuses]

    def ok_counts(self) -> dict[str, int]:
        """Completed ``ok`` slides per object."""
        counts: dict[str, int] = {}
        for s in self.completed_slides():
            name = s["intent"]["object"]
            counts[name] = counts.get(name, 0) + 1
        return counts

    def attempts(self) -> dict[str, int]:
        """Intents (attempted slides, any outcome) per object."""
        counts: dict[str, int] = {}
        for r in self.of_type("intent"):
            counts[r["object"]] = counts.get(r["object"], 0) + 1
        return counts

    def interrupted(self) -> list[dict[str, Any]]:
        """Intents with neither a result nor an error (the slide was cut off)."""
        done = {r["uuid"] for r in self.records if r["type"] in ("result", "error")}
        return [r for r in self.of_type("intent") if r["uuid"] not in done]


def read_log(path: str | Path) -> LogContents:
    """Parse a slide log. A cut last line is skipped with a warning; anything else that is not a
    record of this format raises ``LogError`` naming the line."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise LogError(f"cannot read slide log {path}: {exc}") from None
    lines = raw.split(b"\n")
    ends_cleanly = raw.endswith(b"\n")
    if ends_cleanly:
        lines = lines[:-1]
    parsed: list[dict[str, Any] | None] = []
    for i, line in enumerate(lines, start=1):
        try:
            rec = json.loads(line.decode("utf-8"))
            if not isinstance(rec, dict):
                raise ValueError("not an object")
            parsed.append(rec)
        except (ValueError, UnicodeDecodeError):
            parsed.append(None)
            if i == 1:
                raise LogError(f"{path} is not a slide log: its first line is not a JSON header "
                               f"with format {LOG_FORMAT!r}") from None
    if not parsed:
        raise LogError(f"{path} is empty: not a slide log")
    header = parsed[0]
    if header.get("type") != "header" or header.get("format") != LOG_FORMAT:
        raise LogError(f"{path} is not a slide log of this course (header format "
                       f"{header.get('format')!r}, expected {LOG_FORMAT!r}): refusing to read "
                       "or append to it")
    if header.get("version") != LOG_VERSION:
        raise LogError(f"{path} is a slide log of version {header.get('version')}; this code "
                       f"reads version {LOG_VERSION}")
    out = LogContents(header)
    seen_intents: set[str] = set()
    seen_ends: dict[str, int] = {}
    for i, rec in enumerate(parsed[1:], start=2):
        if rec is None:
            last = i == len(parsed)
            follows = parsed[i] if i < len(parsed) else None  # the record after line i
            allowed = (follows is not None and follows.get("type") == "resume"
                       and follows.get("after_truncated_line") == i)
            if last and not ends_cleanly:
                warnings.warn(f"{path}: line {i} was cut off (a crash while writing); skipped",
                              stacklevel=2)
                out.truncated_line = i
                continue
            if allowed:
                continue
            raise LogError(f"{path}: line {i} is not valid JSON: the log is corrupt (only a cut "
                           "last line is tolerated)")
        kind = rec.get("type")
        if kind not in RECORD_TYPES or kind == "header":
            raise LogError(f"{path}: line {i} has record type {kind!r}; allowed after the header: "
                           f"{list(RECORD_TYPES[1:])}")
        uid = rec.get("uuid")
        if kind == "intent":
            if uid in seen_intents:
                raise LogError(f"{path}: line {i} repeats the intent of slide {uid!r}: the log "
                               "is corrupt (two writers, or a copied line)")
            seen_intents.add(uid)
        if kind in ("result", "error"):
            if uid not in seen_intents:
                raise LogError(f"{path}: line {i} is a {kind} for uuid {uid!r} with no intent "
                               "before it: the log is corrupt")
            if uid in seen_ends:
                raise LogError(f"{path}: line {i} is a second outcome of slide {uid!r} (the "
                               f"first is line {seen_ends[uid]}): the log is corrupt (two "
                               "writers, or a copied line)")
            seen_ends[uid] = i
        out.records.append(rec)
    return out


class SlideLog:
    """Appends records to a slide log: ``SlideLog.open(path, header)`` creates it or reopens it
    for resuming (checking that it is a log of this format), holding its exclusive lock."""

    def __init__(self, path: Path, contents: LogContents, handle: Any) -> None:
        self.path = path
        self.contents = contents
        self._f = handle

    @classmethod
    def open(cls, path: str | Path, header: Mapping[str, Any], command: str = "",
             check: Callable[[dict[str, Any]], None] | None = None) -> SlideLog:
        """Create ``path`` with ``header`` (format and version are added), or reopen it.

        The file's exclusive lock is taken first (``LogLockedError`` if another process holds
        it). Reopening calls ``check(existing header)`` (which raises to refuse a resume with
        other settings) before anything is written, writes the newline a last record may lack,
        then appends a ``resume`` record (naming a cut last line, if any). Raises ``LogError``
        for a foreign or corrupt file.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        handle = open(path, "ab")  # noqa: SIM115 - kept open (and locked) until close()
        try:
            try:
                fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise LogLockedError(f"{path} is being written by another process (it holds "
                                     "the log's lock): one collector per log; wait for it or "
                                     "use another --log") from None
            if path.stat().st_size > 0:
                contents = read_log(path)
                if check is not None:
                    check(contents.header)
                log = cls(path, contents, handle)
                cut = contents.truncated_line
                with open(path, "rb") as f:
                    f.seek(-1, os.SEEK_END)
                    lacks_newline = f.read(1) != b"\n"
                # the newline and the resume record in one write: a crash between the two
                # would leave a cut line that ends in a newline, with no resume naming it
                log.append({"type": "resume", "time": utc_now(), "command": command,
                            **({"after_truncated_line": cut} if cut is not None else {})},
                           prefix=b"\n" if lacks_newline else b"")
                return log
            head = {"type": "header", "format": LOG_FORMAT, "version": LOG_VERSION,
                    "created": utc_now(), "command": command, **dict(header)}
            handle.write((json.dumps(head) + "\n").encode())
            handle.flush()
            os.fsync(handle.fileno())
            return cls(path, LogContents(head), handle)
        except BaseException:
            handle.close()  # releases the lock
            raise

    def _write_raw(self, data: bytes) -> None:
        self._f.write(data)
        self._f.flush()
        os.fsync(self._f.fileno())

    def append(self, record: Mapping[str, Any], prefix: bytes = b"") -> None:
        """Append one record as one line (after ``prefix``, in the same write), flushed and
        synced before returning."""
        rec = dict(record)
        if rec.get("type") not in RECORD_TYPES[1:]:
            raise ValueError(f"record type must be one of {list(RECORD_TYPES[1:])}")
        self._write_raw(prefix + (json.dumps(rec, allow_nan=True) + "\n").encode())
        self.contents.records.append(rec)

    def close(self) -> None:
        """Close the file, which releases its lock."""
        self._f.close()

    def __enter__(self) -> SlideLog:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
