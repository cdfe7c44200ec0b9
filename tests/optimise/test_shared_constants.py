"""Shared constants have one definition, in modules light enough for the CLI parser."""

from __future__ import annotations

import ast
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

import cutctl
from cutctl.optimise import objectives

PACKAGE = Path(cutctl.__file__).parent
SHARED = ("FEATURE_NAMES", "MODEL_FEATURES", "RHO_MIN", "RHO_MAX", "JOURNAL_NAME",
          "N_EXPERT_TRIALS")


def _module_level_definitions() -> Counter[str]:
    found: Counter[str] = Counter()
    for path in PACKAGE.rglob("*.py"):
        for node in ast.parse(path.read_text(encoding="utf-8")).body:
            targets = (node.targets if isinstance(node, ast.Assign)
                       else [node.target] if isinstance(node, ast.AnnAssign) else [])
            for target in targets:
                if isinstance(target, ast.Name) and target.id in SHARED:
                    found[target.id] += 1
    return found


def test_each_shared_constant_is_defined_once_in_the_package() -> None:
    definitions = _module_level_definitions()
    assert {name: definitions[name] for name in SHARED} == {name: 1 for name in SHARED}


def test_the_users_see_the_same_objects() -> None:
    from cutctl import api
    from cutctl.forces import features
    from cutctl.optimise import bo, journal, sweep
    from cutctl.skill import rho

    assert objectives.FEATURE_NAMES is features.FEATURE_NAMES is sweep.FEATURE_NAMES
    assert (bo.RHO_MIN, bo.RHO_MAX) == (rho.RHO_MIN, rho.RHO_MAX) == (1.0, 10.0)
    assert sweep.RHO_MIN is rho.RHO_MIN and sweep.RHO_MAX is rho.RHO_MAX
    assert api._journal_path(Path("no-such-folder"), False).name == journal.JOURNAL_NAME


def test_parsers_do_not_import_the_force_model_or_the_generator() -> None:
    code = ("import sys, cutctl.optimise.command, cutctl.forces.command, "
            "cutctl.skill.command; "
            "print(sorted(m for m in ('hmmlearn', 'sklearn', 'scipy.signal', "
            "'cutctl.forces.features', 'cutctl.skill.generate') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_a_broken_install_is_not_reported_as_bad_input(monkeypatch: pytest.MonkeyPatch) -> None:
    """No ImportError fallback: a missing force model is a bug, not an InputError."""
    monkeypatch.setitem(sys.modules, "cutctl.forces.reference", None)
    with pytest.raises(ImportError):
        objectives._load_reference()
