"""Every TOML reader refuses every wrong type with a ConfigError, and the command line
with exit 2 and one line.

The readers (scene, scalpel, tissue, realism, force model, dynamics) are fuzzed with
hypothesis: one value of the shipped file, anywhere in it (a table, a key, an element of
a list at any depth), is replaced by a value of another type (text, numeric text, a
bool, a list, a table, NaN, an infinity, a huge integer, a nested or empty list). The
reader either accepts the file (the new value happens to be valid: an int for a float)
or raises :class:`cutctl.errors.ConfigError`; nothing else (a ValueError from numpy, a
TypeError, a KeyError) may escape.
"""

from __future__ import annotations

import json
import math
import shutil
import tempfile
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cutctl.cli import main
from cutctl.errors import ConfigError
from cutctl.files import toml_number, toml_numbers
from cutctl.paths import ROBOTS_DIR


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(type(v))


def dumps(document: dict[str, Any]) -> str:
    """A TOML text of ``document`` (tables as [headers], everything else inline)."""
    lines: list[str] = []

    def table(path: list[str], node: dict[str, Any]) -> None:
        if path:
            lines.append("[" + ".".join(json.dumps(p) for p in path) + "]")
        for key, value in node.items():
            if not isinstance(value, dict):
                lines.append(f"{json.dumps(key)} = {_value(value)}")
        for key, value in node.items():
            if isinstance(value, dict):
                table([*path, key], value)

    table([], document)
    return "\n".join(lines) + "\n"


def _paths(node: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every place in the document: tables, keys and list elements at any depth."""
    out = [prefix] if prefix else []
    if isinstance(node, dict):
        for key, value in node.items():
            out += _paths(value, (*prefix, key))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            out += _paths(value, (*prefix, i))
    return out


def _replaced(document: Any, path: tuple[Any, ...], value: Any) -> Any:
    if not path:
        return value
    head, rest = path[0], path[1:]
    if isinstance(document, dict):
        return {k: (_replaced(v, rest, value) if k == head else v) for k, v in document.items()}
    return [(_replaced(v, rest, value) if i == head else v) for i, v in enumerate(document)]


def _at(document: Any, path: tuple[Any, ...]) -> Any:
    for part in path:
        document = document[part]
    return document


def _is_number(value: Any, integer: bool = False) -> bool:
    kinds = int if integer else int | float
    return (not isinstance(value, bool) and isinstance(value, kinds)
            and math.isfinite(value))


WRONG = st.one_of(
    st.text(max_size=4), st.sampled_from(["x", "0.5", "1", "nan", ""]), st.booleans(),
    st.sampled_from([math.nan, math.inf, -math.inf, 2 ** 62, -(2 ** 62), 0, -1, 1e300]),
    st.lists(st.one_of(st.text(max_size=2), st.booleans(), st.integers(-3, 3)), max_size=4),
    st.sampled_from([[], [[1.0]], [[0.1, 0.2, 0.3]], {"a": 1}, {}, {"x": [1, "y"]}]),
)


def _reader_cases() -> dict[str, tuple[str, Callable[[Path], Any]]]:
    from cutctl.forces.settings import load_settings
    from cutctl.robot.config import load_scalpel_config, load_scene_config
    from cutctl.sim.plant import load_panda_dynamics
    from cutctl.sim.realism import load_realism
    from cutctl.sim.tissue.config import load_tissue_config

    return {
        "scene": ("scene.toml", load_scene_config),
        "scalpel": ("scalpel.toml", load_scalpel_config),
        "tissue": ("tissue.toml", load_tissue_config),
        "realism": ("realism.toml", lambda path: load_realism("lab", path)),
        "force model": ("force_model.toml", load_settings),
        "dynamics": ("panda_dynamics.toml", load_panda_dynamics),
    }


READERS = _reader_cases()


@pytest.mark.parametrize("reader", sorted(READERS))
def test_every_reader_reads_its_shipped_file_written_back(reader: str) -> None:
    """The fuzz's starting point: the shipped file round-trips through :func:`dumps`."""
    name, read = READERS[reader]
    document = tomllib.loads((ROBOTS_DIR / name).read_text())
    with tempfile.TemporaryDirectory() as tmp:
        shutil.copy(ROBOTS_DIR / "panda_dynamics.toml", tmp)  # realism names it
        path = Path(tmp) / name
        path.write_text(dumps(document))
        assert tomllib.loads(path.read_text()) == document
        read(path)


@pytest.mark.parametrize("reader", sorted(READERS))
@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_a_wrong_type_anywhere_is_a_config_error(reader: str, data: st.DataObject) -> None:
    name, read = READERS[reader]
    document = tomllib.loads((ROBOTS_DIR / name).read_text())
    path_in_document = data.draw(st.sampled_from(_paths(document)), label="where")
    wrong = data.draw(WRONG, label="value")
    mutated = _replaced(document, path_in_document, wrong)
    original = _at(document, path_in_document)
    # A number (or a list of them) replaced by anything that is not a number of the same
    # kind must be refused, not converted (numpy would parse "0.5" and take true as 1).
    must_refuse = (_is_number(original) and not _is_number(wrong, integer=type(original) is int)
                   and (reader != "realism" or path_in_document[0] == "lab"))
    with tempfile.TemporaryDirectory() as tmp:
        shutil.copy(ROBOTS_DIR / "panda_dynamics.toml", tmp)
        path = Path(tmp) / name
        path.write_text(dumps(mutated))
        try:
            read(path)
        except ConfigError as exc:
            assert "\n" not in str(exc) and tmp in str(exc)  # names the file at fault
        else:
            assert not must_refuse, f"{path_in_document} = {wrong!r} was accepted"


@settings(max_examples=200, deadline=None)
@given(value=st.one_of(WRONG, st.floats(), st.integers(-2 ** 63, 2 ** 63 - 1)))
def test_the_typed_accessors(value: Any) -> None:
    """A number is a finite int or float (no bool, no text); a vector of 3 is a list of
    3 such numbers, equal to numpy's conversion of it."""
    number = toml_number(value)
    is_number = (not isinstance(value, bool) and isinstance(value, int | float)
                 and math.isfinite(value))
    assert (number is not None) == is_number
    if is_number:
        assert number == float(value)
    vector = [value, 0.5, 1]
    parsed = toml_numbers(vector, (3,))
    assert (parsed is not None) == is_number
    if parsed is not None:
        np.testing.assert_array_equal(parsed, np.asarray(vector, dtype=np.float64))
    assert toml_numbers([vector, vector], (2, 3)) is None or is_number
    assert toml_numbers(vector, (2,)) is None and toml_numbers([vector], (3,)) is None


@pytest.mark.parametrize("where, value, key", [
    ("phantom.position", [0.55, "x", 0.1], "phantom.position"),
    ("phantom.position", [0.55, True, 0.1], "phantom.position"),
    ("phantom.position", [0.55, "0.1", 0.1], "phantom.position"),
    ("phantom.size", [[0.1], 0.1, 0.1], "phantom.size"),
    ("phantom.yaw_deg", True, "phantom.yaw_deg"),
    ("table.height", "0.0", "table.height"),
])
def test_a_scene_of_a_wrong_type_exits_2_with_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], where: str, value: Any,
        key: str) -> None:
    """Through the command line (``check``, which reads the scene first): exit 2, one
    line naming the key, nothing written."""
    document = tomllib.loads((ROBOTS_DIR / "scene.toml").read_text())
    table, name = where.split(".")
    document[table][name] = value
    scene = tmp_path / "scene.toml"
    scene.write_text(dumps(document))
    out = tmp_path / "out"
    code = main(["check", str(Path("trajectories/example.npz").resolve()), "--scene",
                 str(scene), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("cutctl: error: ") and key in err
    assert not out.exists()
