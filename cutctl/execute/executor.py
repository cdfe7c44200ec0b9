"""The executor interface: a joint reference in, a measured state log out.

The pipeline (:mod:`cutctl.execute.pipeline`) plans, solves the IK and checks
every limit before motion, then hands the joint reference to an executor:

* ``sim``: the MuJoCo simulation (:class:`cutctl.sim.executor.SimExecutor`);
* ``fci``: a Franka through the Franka Control Interface (:mod:`cutctl.fci`).

An executor is anything with a ``name`` and a ``run`` method of this shape
(structural typing: executors do not import this package, which sits above them).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

from cutctl.robot.execution import ExecutionRecord, JointReference


@runtime_checkable
class Executor(Protocol):
    """Executes a checked joint reference at the control rate and logs what it measured."""

    name: str  # "sim" | "fci"

    def run(self, reference: JointReference, progress: bool = False) -> ExecutionRecord:
        """Execute ``reference`` (sample 0 is the start configuration) and return the log.

        Raises:
            ExecutionRefused: the executor stopped the motion (fault, lost connection);
                the record gathered so far, if any, is in the exception's details.
        """
        ...
