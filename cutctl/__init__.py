"""cutctl: robotic elliptical excisions with human-like tool-tissue interactions.

Data flow (see ``DESIGN.md``)::

    skill (model T) -> traj.npz -> motion (ruckig timing) -> ik (Pinocchio QP | mink)
        -> robot limits check -> sim (MuJoCo torque control, tissue, F/T sensor)
        -> report -> forces (model F features) -> optimise (BO, sweeps)

The Python API (:mod:`cutctl.api`), at the top level::

    import cutctl
    traj = cutctl.generate(rho=3.0, seed=1)                  # cutctl.Trajectory
    traj.save("traj.npz"); traj = cutctl.load_trajectory("traj.npz")
    chk = cutctl.check(traj, robot_model="fr3")              # cutctl.CheckResult
    run = cutctl.execute(traj, out="run/", realism="lab")    # cutctl.Run
    f = cutctl.features(run)                                 # .raw, .z
    res = cutctl.bo(objective="Smoothness", iterations=6, out="bo/")  # cutctl.sweep too

and :mod:`cutctl.testing` for users' own pytest suites (``assert_executable``). The
names are imported lazily (module ``__getattr__``, PEP 562): ``import cutctl`` loads
neither numpy, MuJoCo nor Pinocchio; each is imported by the first function that needs
it. Bad input raises :class:`InputError` (a ``ValueError``) with the command line's
message; an unsafe trajectory is a result with ``status == "failed"``, not an error.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from cutctl.errors import CutctlError, ExecutionRefused, InputError, RunFailed

__version__ = "0.1.0"

# Public name -> module it lives in (imported on first access).
_LAZY: dict[str, str] = {
    "generate": "cutctl.api",
    "load_trajectory": "cutctl.api",
    "check": "cutctl.api",
    "execute": "cutctl.api",
    "features": "cutctl.api",
    "bo": "cutctl.api",
    "sweep": "cutctl.api",
    "CheckResult": "cutctl.api",
    "Run": "cutctl.api",
    "Study": "cutctl.api",
    "Trajectory": "cutctl.trajectory",
    "ExecuteOptions": "cutctl.execute.pipeline",
    "FeatureResult": "cutctl.forces.features",
}

__all__ = ["CheckResult", "CutctlError", "ExecuteOptions", "ExecutionRefused", "FeatureResult",
           "InputError", "Run", "RunFailed", "Study", "Trajectory", "__version__", "bo",
           "check", "execute", "features", "generate", "load_trajectory", "sweep"]

if TYPE_CHECKING:
    from cutctl.api import (
        CheckResult,
        Run,
        Study,
        bo,
        check,
        execute,
        features,
        generate,
        load_trajectory,
        sweep,
    )
    from cutctl.execute.pipeline import ExecuteOptions
    from cutctl.forces.features import FeatureResult
    from cutctl.trajectory import Trajectory


def __getattr__(name: str) -> Any:
    """The API's names, imported on first use (PEP 562)."""
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'cutctl' has no attribute {name!r}")
    import importlib

    if name == "execute":  # the package cutctl.execute, callable (its docstring says why)
        return importlib.import_module("cutctl.execute")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # once: later accesses skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
