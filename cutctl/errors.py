"""All cutctl exceptions, in one place.

Every user-facing failure is one of these types. The command line maps
:class:`InputError` (and subclasses) to exit code 2 and
:class:`ExecutionRefused` to exit code 3; any other exception is a bug.
"""

from __future__ import annotations


class CutctlError(Exception):
    """Base class of every error raised on purpose by cutctl."""


class InputError(CutctlError, ValueError):
    """Bad input or usage: a file, key, value or argument is wrong (exit code 2).

    A ``ValueError`` too, so that API callers can catch it as one."""


class TrajectoryFileError(InputError):
    """A traj.npz / demonstration file is missing, unreadable or violates its contract."""


class ConfigError(InputError):
    """A configuration file under ``robots/`` (or given by the user) is invalid."""


class ModelFileError(InputError):
    """A behaviour-model JSON file is missing or invalid."""


class NotEnoughDataError(InputError):
    """A signal is too short (or too degenerate) to fit a model to it."""


class ExecutionRefused(CutctlError):
    """The trajectory cannot be executed safely (exit code 3).

    Attributes:
        reason: One-line human-readable reason, naming time, joint or axis.
        details: Machine-readable details (goes into ``report.json``).
    """

    def __init__(self, reason: str, details: dict | None = None) -> None:
        super().__init__(reason)
        self.reason = reason
        self.details = details or {}


class UnreachableError(ExecutionRefused):
    """The blade target is outside the workspace: IK cannot track it within tolerance."""


class LimitViolation(ExecutionRefused):
    """A joint or Cartesian limit would be exceeded."""


class RunFailed(ExecutionRefused):
    """``raise_for_status()`` of a failed check or run (:mod:`cutctl.api`).

    Attributes:
        report: The run's report.json content.
    """

    def __init__(self, reason: str, details: dict | None = None,
                 report: dict | None = None) -> None:
        super().__init__(reason, details)
        self.report = report or {}


class SolverError(CutctlError):
    """A numerical solver (QP, HMM, ...) failed where it must not."""


class RenderError(CutctlError):
    """Rendering is impossible here: no OpenGL (EGL, OSMesa, a display) or no ffmpeg."""


class WorkerDied(RuntimeError):
    """A forked helper process (:mod:`cutctl.execute.worker`) ended without answering, or
    failed with an error that could not be sent back; the caller does without it."""


class ExecutionFault(ExecutionRefused):
    """The executor stopped the motion part-way (fault, lost connection, Ctrl-C).

    Attributes:
        record: What was measured until the stop (a
            :class:`cutctl.robot.execution.ExecutionRecord`), or None.
    """

    def __init__(self, reason: str, details: dict | None = None,
                 record: object | None = None) -> None:
        super().__init__(reason, details)
        self.record = record


class ForceSensorError(CutctlError):
    """A force/torque source failed: no first sample, a stall or a fault mid-run.

    Raised in the executor's tick, it stops the motion like any other fault there (exit
    3, failed report, partial log); before motion it becomes a refusal.
    """
