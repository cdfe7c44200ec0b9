"""JSONL journal: round trip, durability, truncated last line, mismatched header."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from cutctl.errors import InputError
from cutctl.optimise.journal import Journal, JournalRecord, load_journal, make_header


def record(i: int, value: float | None = 0.5, status: str = "ok") -> JournalRecord:
    return JournalRecord(i, 1.0 + i, 100 + i, status, None if status == "ok" else "refused",
                         value, {"Smoothness": 0.8 + i / 100, "Energy": math.nan},
                         {"Smoothness": 0.1 * i}, 0.25)


def test_round_trip_and_each_line_is_on_disk_at_once(tmp_path: Path) -> None:
    path = tmp_path / "j.jsonl"
    header = make_header("bo", {"objective": "max:Smoothness", "seed": 3})
    with Journal.create(path, header) as journal:
        for i in range(3):
            journal.append(record(i))
            # Readable by another reader before the journal is closed.
            _, on_disk, _ = load_journal(path, header)
            assert len(on_disk) == i + 1
        journal.append(record(3, None, "failed"))
    loaded_header, records, valid = load_journal(path, header)
    assert loaded_header == header
    assert valid == path.stat().st_size
    assert [r.index for r in records] == [0, 1, 2, 3]
    assert records[1].raw["Smoothness"] == 0.81  # exact float round trip
    assert math.isnan(records[1].raw["Energy"])  # non-finite stored as null
    assert records[3].status == "failed" and records[3].reason == "refused"
    assert records[3].value is None


def test_truncated_last_line_is_dropped_and_overwritten(tmp_path: Path) -> None:
    path = tmp_path / "j.jsonl"
    header = make_header("bo", {"x": 1})
    with Journal.create(path, header) as journal:
        for i in range(3):
            journal.append(record(i))
    text = path.read_bytes()
    cut = text[: len(text) - 20]  # kill the last write part-way
    path.write_bytes(cut)
    _, records, valid = load_journal(path, header)
    assert [r.index for r in records] == [0, 1]
    assert valid == cut.rfind(b"\n") + 1
    with Journal.resume(path, header) as journal:
        assert len(journal.records) == 2
        journal.append(record(2, 0.75))
    _, records, _ = load_journal(path, header)
    assert [r.index for r in records] == [0, 1, 2]
    assert records[2].value == 0.75
    # Every line is whole JSON again.
    for line in path.read_text().splitlines():
        json.loads(line)


def test_garbage_last_line_with_newline_is_dropped(tmp_path: Path) -> None:
    path = tmp_path / "j.jsonl"
    header = make_header("sweep", {})
    with Journal.create(path, header) as journal:
        journal.append(record(0))
    with open(path, "ab") as fh:
        fh.write(b'{"type": "evalu\n')
    _, records, _ = load_journal(path, header)
    assert len(records) == 1


def test_corrupt_middle_line_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "j.jsonl"
    header = make_header("bo", {})
    with Journal.create(path, header) as journal:
        journal.append(record(0))
        journal.append(record(1))
    lines = path.read_text().splitlines(keepends=True)
    lines[1] = "not json\n"
    path.write_text("".join(lines))
    with pytest.raises(InputError, match="line 2"):
        load_journal(path, header)


def test_other_run_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "j.jsonl"
    with Journal.create(path, make_header("bo", {"objective": "max:Smoothness"})):
        pass
    with pytest.raises(InputError, match="objective"):
        Journal.resume(path, make_header("bo", {"objective": "min:Energy"}))
    with pytest.raises(InputError, match="kind"):
        Journal.resume(path, make_header("sweep", {"objective": "max:Smoothness"}))
    with pytest.raises(InputError, match="already exists"):
        Journal.create(path, make_header("bo", {"objective": "max:Smoothness"}))


def test_refusal_names_the_nested_entry_that_changed(tmp_path: Path) -> None:
    path = tmp_path / "j.jsonl"
    inputs = {"behaviour_model_sha256": "a" * 64, "nominal_sha256": "b" * 64}
    with Journal.create(path, make_header("bo", {"objective": "x", "inputs": inputs})):
        pass
    changed = {**inputs, "nominal_sha256": "c" * 64}
    with pytest.raises(InputError, match=r"\(inputs\.nominal_sha256: journal has "
                                         r"'bbbbbbbbbbbb\.\.\.', this run 'cccccccccccc\.\.\.'\)"):
        Journal.resume(path, make_header("bo", {"objective": "x", "inputs": changed}))
    with pytest.raises(InputError, match=r"inputs\.behaviour_model_sha256: journal has 'a"):
        Journal.resume(path, make_header("bo", {"objective": "x",
                                                "inputs": {"nominal_sha256": "b" * 64}}))
    with Journal.resume(path, make_header("bo", {"objective": "x", "inputs": dict(inputs)})):
        pass


def test_no_header_is_an_error(tmp_path: Path) -> None:
    path = tmp_path / "j.jsonl"
    path.write_text(json.dumps(record(0).to_json()) + "\n")
    with pytest.raises(InputError, match="header"):
        load_journal(path)


def test_open_creates_resumes_or_refuses(tmp_path: Path) -> None:
    path = tmp_path / "j.jsonl"
    header = make_header("sweep", {"seeds": 2})
    with Journal.open(path, header, resume=True) as journal:  # nothing to resume: created
        journal.append(record(0))
    with Journal.open(path, header, resume=True) as journal:
        assert [r.index for r in journal.records] == [0]
        journal.append(record(1))
    with pytest.raises(InputError, match="already exists"):
        Journal.open(path, header, resume=False)
    with pytest.raises(InputError):
        Journal.open(path, make_header("sweep", {"seeds": 3}), resume=True)
    assert [r.index for r in load_journal(path, header)[1]] == [0, 1]
