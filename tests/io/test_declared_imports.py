"""Every third-party module the tests, the package and the tools import is declared.

A fresh machine has only what ``pyproject.toml`` declares: a test that imports a module
which some other package happened to bring along (mpmath, once) passes on the machine
that has it and fails for a new user. So each file's imports are read with :mod:`ast` and
each top-level module is traced to the distributions that provide it:

* modules: ``import a.b`` and ``from a.b import c`` (absolute only; relative imports are
  local), anywhere in the file (inside functions too), the literal names given to
  ``pytest.importorskip``, ``importlib.import_module``, ``importlib.util.find_spec`` and
  ``__import__``, and the imports of code strings that parse as Python (the ``python -c``
  probes the tests run in child interpreters);
* not checked: the standard library (:data:`sys.stdlib_module_names`), ``__future__`` and
  the project's own packages (``cutctl``, ``tests``, ``tools``);
* module to distribution: :func:`importlib.metadata.packages_distributions` (its keys cut
  at the first dot: on Python 3.11 a single-file extension module such as ruckig's is
  keyed by its file name), else the installed distribution whose RECORD lists the
  module's file (cmeel wheels such as ``pin`` install ``pinocchio`` under
  ``cmeel.prefix/``), else, for a module not installed here (behind ``importorskip``), a
  distribution of the module's own name;
* declared: ``[project] dependencies`` and every ``[project.optional-dependencies]``
  extra (a module behind ``pytest.importorskip`` must still be in some extra). The names
  are compared normalised (PEP 503: lower case, runs of ``-_.`` as ``-``); markers and
  versions do not matter here.
"""

from __future__ import annotations

import ast
import functools
import importlib.metadata
import importlib.util
import os
import re
import sys
import tomllib
from collections.abc import Iterable, Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
LOCAL = frozenset({"cutctl", "tests", "tools", "__future__"})
# Scripts that run in a venv of their own, and the distributions installed there, because
# their pins conflict with the project's: declared where that venv is made (.ci/run, and
# the README for users), which test_own_venvs_are_made_by_ci checks.
OWN_VENVS: dict[str, frozenset[str]] = {
    "tools/franka_sim_server.py": frozenset({"franka-sim"}),  # .ci/run's start_franka_sim
}
# Calls whose first (string) argument names a module that the code imports.
IMPORTING_CALLS = frozenset({"importorskip", "import_module", "find_spec", "__import__"})
_NAME = re.compile(r"\s*([A-Za-z0-9](?:[A-Za-z0-9._-]*[A-Za-z0-9])?)")


def canonical(name: str) -> str:
    """PEP 503 normalised distribution name."""
    return re.sub(r"[-_.]+", "-", name).lower()


def requirement_name(requirement: str) -> str:
    """The distribution name of a PEP 508 requirement (``ray[default]>=2.9`` -> ``ray``)."""
    match = _NAME.match(requirement)
    assert match is not None, f"not a PEP 508 requirement: {requirement!r}"
    return canonical(match.group(1))


def declared_distributions(pyproject: dict) -> set[str]:  # type: ignore[type-arg]
    """Normalised names in ``[project] dependencies`` and every optional extra."""
    project = pyproject["project"]
    requirements = list(project.get("dependencies", []))
    for extra in project.get("optional-dependencies", {}).values():
        requirements += extra
    return {requirement_name(r) for r in requirements}


def _called_name(call: ast.Call) -> str | None:
    func = call.func
    if isinstance(func, ast.Attribute):
        return func.attr
    if isinstance(func, ast.Name):
        return func.id
    return None


def imported_modules(source: str) -> Iterator[tuple[str, int]]:
    """(dotted module name, line) of every import ``source`` makes (see the module doc)."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0 and node.module:
                yield node.module, node.lineno
        elif isinstance(node, ast.Call) and _called_name(node) in IMPORTING_CALLS:
            if node.args and isinstance(node.args[0], ast.Constant) \
                    and isinstance(node.args[0].value, str):
                yield node.args[0].value, node.lineno
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) \
                and "import " in node.value:
            try:
                inner = list(imported_modules(node.value))
            except SyntaxError:  # prose, not code
                continue
            for name, _ in inner:
                yield name, node.lineno


def third_party(names: Iterable[tuple[str, int]]) -> dict[str, int]:
    """Top-level module -> first line, standard library and local packages left out."""
    found: dict[str, int] = {}
    for name, line in names:
        top = name.split(".")[0]
        if top and top not in sys.stdlib_module_names and top not in LOCAL:
            found.setdefault(top, line)
    return found


@functools.cache
def _packages_distributions() -> dict[str, frozenset[str]]:
    table: dict[str, set[str]] = {}
    for key, dists in importlib.metadata.packages_distributions().items():
        table.setdefault(key.split(".")[0], set()).update(dists)
    return {key: frozenset(canonical(d) for d in dists) for key, dists in table.items()}


@functools.cache
def distributions_of(module: str) -> frozenset[str]:
    """Normalised names of the distributions that provide top-level ``module``."""
    known = _packages_distributions().get(module)
    if known:
        return known
    spec = importlib.util.find_spec(module)
    if spec is None or spec.origin is None or not os.path.isabs(spec.origin):
        return frozenset({canonical(module)})  # not installed here: its own name
    owners = set()
    for dist in importlib.metadata.distributions():
        relative = os.path.relpath(spec.origin, str(dist.locate_file("")))
        if not relative.startswith("..") and any(str(f) == relative for f in dist.files or ()):
            owners.add(canonical(dist.metadata["Name"]))
    return frozenset(owners or {canonical(module)})


def undeclared(files: Iterable[Path], declared: set[str]) -> list[str]:
    """``path:line: module (from distributions)`` for each import nothing declares."""
    problems = []
    for path in sorted(files):
        imports = third_party(imported_modules(path.read_text(encoding="utf-8")))
        for module, line in sorted(imports.items()):
            dists = distributions_of(module)
            where = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
            if not dists & (declared | OWN_VENVS.get(str(where), frozenset())):
                problems.append(f"{where}:{line}: {module} (from {', '.join(sorted(dists))})")
    return problems


@pytest.fixture(scope="module")
def declared() -> set[str]:
    with open(ROOT / "pyproject.toml", "rb") as handle:
        return declared_distributions(tomllib.load(handle))


@pytest.mark.parametrize("folder", ["tests", "cutctl", "tools"])
def test_every_import_is_a_declared_dependency(folder: str, declared: set[str]) -> None:
    files = list((ROOT / folder).rglob("*.py"))
    assert files
    assert undeclared(files, declared) == []


def test_own_venvs_are_made_by_ci() -> None:
    """Each distribution of :data:`OWN_VENVS` is pinned in a ``pip install`` of .ci/run
    (the script's venv is made there), and each script exists."""
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    for script, dists in OWN_VENVS.items():
        assert (ROOT / script).is_file(), script
        for dist in dists:
            assert re.search(rf"pip install[^\n]*[\"']?{re.escape(dist)}==", ci), dist


def test_mpmath_undeclared_would_be_caught(declared: set[str]) -> None:
    """Without mpmath in ``dev`` (as before issue 18) the quaternion test's import is
    reported, with the line it is on."""
    quaternion_test = ROOT / "tests" / "motion" / "test_quaternions.py"
    problems = undeclared([quaternion_test], declared - {"mpmath"})
    assert len(problems) == 1 and problems[0].startswith("tests/motion/test_quaternions.py:")
    assert ": mpmath (from mpmath)" in problems[0]
    assert undeclared([quaternion_test], declared) == []


def test_every_kind_of_import_is_read(tmp_path: Path) -> None:
    """Plain, from-, function-level, importorskip, import_module and ``python -c``
    imports are all checked; stdlib, relative and local imports are not."""
    probe = tmp_path / "test_probe.py"
    # One line per "|": as one string this is no Python, so this file's own walk does not
    # read the probe's imports as imports this file makes.
    probe.write_text(
        "import os, json|"
        "import numpy.linalg as la|"
        "from . import helpers|"
        "from cutctl.spatial import skew|"
        "import pytest|"
        "def f():|"
        "    from undeclared_one.sub import thing|"
        "    yaml = pytest.importorskip('undeclared_two')|"
        "    importlib.import_module('undeclared_three.x')|"
        "CODE = 'import sys; import undeclared_four'|"
        "TEXT = 'prose that mentions import of nothing'|".replace("|", "\n"), encoding="utf-8")
    problems = undeclared([probe], {"numpy", "pytest"})
    assert [p.split(": ")[1].split(" ")[0] for p in problems] == [
        "undeclared_four", "undeclared_one", "undeclared_three", "undeclared_two"]
    assert [p.split(":")[1] for p in problems] == ["10", "7", "9", "8"]


def test_distributions_are_found_for_renamed_and_cmeel_modules() -> None:
    """Import names that differ from their distribution's: PIL (pillow), sklearn
    (scikit-learn), pinocchio (pin: a cmeel wheel, under cmeel.prefix), and a single-file
    extension module (ruckig)."""
    assert "pillow" in distributions_of("PIL")
    assert "scikit-learn" in distributions_of("sklearn")
    assert "pin" in distributions_of("pinocchio")
    assert "ruckig" in distributions_of("ruckig")
    assert distributions_of("surely_no_such_module_here") == {"surely-no-such-module-here"}


def test_requirement_names_are_normalised() -> None:
    assert requirement_name("ray[default]>=2.9") == "ray"
    assert requirement_name("imageio_ffmpeg>=0.5") == "imageio-ffmpeg"
    assert requirement_name('pylibfranka>=0.21; python_version < "3.13"') == "pylibfranka"
    assert requirement_name("Example.Robot_Data") == "example-robot-data"
