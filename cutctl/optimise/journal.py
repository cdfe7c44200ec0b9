"""Append-only JSONL journal of completed evaluations (a killed run resumes from it).

Format: UTF-8 text, one JSON object per line.

- Line 1, the header: ``{"type": "header", "version": 1, "kind": "bo" | "sweep",
  "config": {...}}``. ``config`` holds everything that decides the results
  (objective, settings, seeds, ranges, and under ``inputs`` the SHA-256
  digests of the files the trials read, :mod:`cutctl.optimise.provenance`); a
  journal is only ever continued by a run with an identical config, and a
  refusal names the first differing entry (e.g. ``inputs.behaviour_model_sha256``).
- Every further line is one completed evaluation, written the moment it
  completes and then flushed and fsync'ed: ``{"type": "evaluation", "index": i,
  "rho": …, "seed": …, "status": "ok" | "failed", "reason": str | null,
  "value": float | null, "raw": {feature: value}, "z": {feature: value},
  "wall_s": …}``, and on robot runs (``--robot``) an optional ``"role"``: absent or
  ``"trial"`` for an evaluation the GP sees; ``"aborted"`` for a trial stopped by a
  fault, Ctrl-C or the operator (``s`` at the prompt, ``no`` at the confirmation): a
  failed record that no GP is given and no iteration count includes; ``"rejected"`` for
  a BO candidate whose plan failed ``check`` before anything moved: excluded from the
  acquisition's domain (:mod:`cutctl.optimise.bo`), not a trial.

Loading tolerates a truncated last line (a write killed part-way: the line has
no final newline or is not valid JSON) by dropping it; re-opening for append
truncates the file back to the last complete line first, so the next record
starts on a fresh line. Any other malformed line is an error.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from cutctl.errors import InputError

JOURNAL_NAME = "journal.jsonl"  # file name of the journal in a run's --out directory
JOURNAL_VERSION = 1
STATUS_OK = "ok"
STATUS_FAILED = "failed"
ROLE_TRIAL = "trial"  # an evaluation the GP sees (the default; not written)
ROLE_ABORTED = "aborted"  # a trial stopped before its end: failed, never given to the GP
ROLE_REJECTED = "rejected"  # a candidate refused by check before motion: not a trial
ROLES = (ROLE_TRIAL, ROLE_ABORTED, ROLE_REJECTED)


@dataclass(frozen=True)
class JournalRecord:
    """One completed evaluation.

    Attributes:
        index: Evaluation number (0-based, order of completion in BO; in a sweep,
            the trial's position in the (rho, seed) grid).
        rho: Behaviour parameter.
        seed: Trial seed.
        status: ``"ok"`` or ``"failed"``.
        reason: Why it failed (None when ok).
        value: Objective value (None when failed or when there is no objective).
        raw: Raw features.
        z: z-scored features.
        wall_s: Wall time of the evaluation [s].
        role: ``ROLE_TRIAL``, ``ROLE_ABORTED`` or ``ROLE_REJECTED`` (module docstring).
    """

    index: int
    rho: float
    seed: int
    status: str
    reason: str | None = None
    value: float | None = None
    raw: Mapping[str, float] = field(default_factory=dict)
    z: Mapping[str, float] = field(default_factory=dict)
    wall_s: float = 0.0
    role: str = ROLE_TRIAL

    @property
    def ok(self) -> bool:
        """True when the evaluation succeeded."""
        return self.status == STATUS_OK

    @property
    def is_trial(self) -> bool:
        """True for an evaluation the GP sees (neither aborted nor rejected)."""
        return self.role == ROLE_TRIAL

    def to_json(self) -> dict[str, Any]:
        """JSON-able dict (non-finite numbers become null; ``role`` only when not a trial)."""
        obj: dict[str, Any] = {
            "type": "evaluation", "index": self.index, "rho": self.rho, "seed": self.seed,
            "status": self.status, "reason": self.reason, "value": _finite(self.value),
            "raw": {k: _finite(v) for k, v in self.raw.items()},
            "z": {k: _finite(v) for k, v in self.z.items()}, "wall_s": self.wall_s}
        if self.role != ROLE_TRIAL:
            obj["role"] = self.role
        return obj

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> JournalRecord:
        """Inverse of :meth:`to_json` (null numbers become NaN in the feature dicts)."""
        value = obj.get("value")
        role = str(obj.get("role", ROLE_TRIAL))
        if role not in ROLES:
            raise ValueError(f"unknown role {role!r}")
        return cls(index=int(obj["index"]), rho=float(obj["rho"]), seed=int(obj["seed"]),
                   status=str(obj["status"]), reason=obj.get("reason"),
                   value=None if value is None else float(value),
                   raw={k: _nan_if_none(v) for k, v in obj.get("raw", {}).items()},
                   z={k: _nan_if_none(v) for k, v in obj.get("z", {}).items()},
                   wall_s=float(obj.get("wall_s", 0.0)), role=role)


def make_header(kind: str, config: Mapping[str, Any]) -> dict[str, Any]:
    """Header object of a journal of ``kind`` (``"bo"`` or ``"sweep"``)."""
    # Round-trip through JSON so comparisons see exactly what a reload sees.
    return json.loads(json.dumps({"type": "header", "version": JOURNAL_VERSION, "kind": kind,
                                  "config": dict(config)}, allow_nan=False))


def load_journal(path: str | os.PathLike[str],
                 expected_header: Mapping[str, Any] | None = None,
                 ) -> tuple[dict[str, Any], list[JournalRecord], int]:
    """Read a journal.

    Args:
        path: Journal file.
        expected_header: If given, the journal's header must equal it.

    Returns:
        (header, records, valid_bytes): ``valid_bytes`` is the length of the
        prefix of complete lines (a truncated last line is not counted).

    Raises:
        InputError: Missing file, no header, a malformed line other than the
            last, or a header that differs from ``expected_header``.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"journal {p}: no such file")
    data = p.read_bytes()
    lines = data.split(b"\n")
    # After the final "\n" comes either b"" (complete) or a truncated fragment.
    complete, tail = lines[:-1], lines[-1]
    objects: list[dict[str, Any]] = []
    valid = 0
    for number, line in enumerate(complete, start=1):
        try:
            obj = json.loads(line.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            if number == len(complete) and not tail:
                break  # the last line is garbage (killed mid-write): drop it
            raise InputError(f"journal {p}: line {number} is not valid JSON ({exc})") from None
        if not isinstance(obj, dict):
            raise InputError(f"journal {p}: line {number} is not a JSON object")
        objects.append(obj)
        valid += len(line) + 1
    if not objects or objects[0].get("type") != "header":
        raise InputError(f"journal {p}: no header line")
    header = objects[0]
    if expected_header is not None and header != dict(expected_header):
        raise InputError(f"journal {p} was written for a different run "
                         f"({_difference(header, expected_header)}); use another --out "
                         "or the same settings")
    records: list[JournalRecord] = []
    for number, obj in enumerate(objects[1:], start=2):
        try:
            records.append(JournalRecord.from_json(obj))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"journal {p}: line {number} is not an evaluation ({exc})") from None
    return header, records, valid


class Journal:
    """Writer: appends records, each flushed and fsync'ed as it is written.

    Use :meth:`create` for a new journal or :meth:`resume` to continue one.
    """

    def __init__(self, path: Path, handle: IO[bytes], records: list[JournalRecord]) -> None:
        self.path = path
        self._handle = handle
        self.records = records

    @classmethod
    def create(cls, path: str | os.PathLike[str], header: Mapping[str, Any]) -> Journal:
        """Start a new journal at ``path`` (which must not exist) with ``header``."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        try:
            handle = open(p, "xb")
        except FileExistsError:
            raise InputError(f"journal {p} already exists (use --resume to continue it, "
                             "or another --out)") from None
        journal = cls(p, handle, [])
        journal._write_line(dict(header))
        return journal

    @classmethod
    def resume(cls, path: str | os.PathLike[str], header: Mapping[str, Any]) -> Journal:
        """Continue the journal at ``path``: check its header, drop a truncated last line."""
        p = Path(path)
        _, records, valid = load_journal(p, expected_header=header)
        handle = open(p, "r+b")
        handle.truncate(valid)
        handle.seek(valid)
        _sync(handle)
        return cls(p, handle, records)

    @classmethod
    def open(cls, path: str | os.PathLike[str], header: Mapping[str, Any],
             resume: bool) -> Journal:
        """:meth:`resume` the journal at ``path`` when ``resume`` and it exists, else
        :meth:`create` it (refused if it exists)."""
        if resume and Path(path).exists():
            return cls.resume(path, header)
        return cls.create(path, header)

    def append(self, record: JournalRecord) -> None:
        """Write one record, flush and fsync it."""
        self._write_line(record.to_json())
        self.records.append(record)

    def close(self) -> None:
        """Close the file."""
        self._handle.close()

    def __enter__(self) -> Journal:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _write_line(self, obj: Mapping[str, Any]) -> None:
        line = json.dumps(obj, allow_nan=False, separators=(",", ":")) + "\n"
        self._handle.write(line.encode("utf-8"))
        _sync(self._handle)


def _sync(handle: IO[bytes]) -> None:
    handle.flush()
    os.fsync(handle.fileno())


def _finite(value: float | None) -> float | None:
    if value is None:
        return None
    number = float(value)
    return number if math.isfinite(number) else None


def _nan_if_none(value: Any) -> float:
    return math.nan if value is None else float(value)


def _difference(found: Mapping[str, Any], expected: Mapping[str, Any]) -> str:
    """A short description of the first differing header entry (dotted path into config)."""
    for key in ("kind", "version"):
        if found.get(key) != expected.get(key):
            return f"{key}: journal has {found.get(key)!r}, this run {expected.get(key)!r}"
    found_cfg = found.get("config", {}) or {}
    expected_cfg = expected.get("config", {}) or {}
    return _first_difference(found_cfg, expected_cfg, "") or "header differs"


def _first_difference(found: Mapping[str, Any], expected: Mapping[str, Any],
                      prefix: str) -> str | None:
    for key in sorted(set(found) | set(expected)):
        a, b = found.get(key), expected.get(key)
        if a == b:
            continue
        name = f"{prefix}.{key}" if prefix else key
        if isinstance(a, Mapping) and isinstance(b, Mapping):
            inner = _first_difference(a, b, name)
            if inner is not None:
                return inner
        return f"{name}: journal has {_short(a)}, this run {_short(b)}"
    return None


def _short(value: Any) -> str:
    """repr of a header value, long strings (digests) cut to their first 12 characters."""
    if isinstance(value, str) and len(value) > 24:
        return repr(value[:12] + "...")
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."
