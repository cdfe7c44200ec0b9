"""The simulation executor: the MuJoCo closed loop behind the executor interface."""

from __future__ import annotations

from dataclasses import dataclass, field

from cutctl.robot.execution import ExecutionRecord, JointReference
from cutctl.robot.scene import Scene
from cutctl.sim.controller import ImpedanceGains
from cutctl.sim.loop import simulate
from cutctl.sim.tissue.config import load_tissue_model


@dataclass
class SimExecutor:
    """Runs the reference in MuJoCo under joint impedance control, blade in the tissue.

    Attributes:
        scene: The compiled scene.
        tissue: Tissue model kind ("cutting", "viscoelastic", "none").
        gains: Joint impedance bandwidth and damping.
    """

    scene: Scene
    tissue: str = "cutting"
    gains: ImpedanceGains = field(default_factory=ImpedanceGains)
    name: str = "sim"

    def run(self, reference: JointReference, progress: bool = False) -> ExecutionRecord:
        """Simulate the closed loop over the whole reference (see :mod:`cutctl.sim.loop`)."""
        model = load_tissue_model(self.tissue)
        record = simulate(self.scene, reference, model, self.gains, progress=progress)
        record.report.update({
            "controller": {"type": "joint impedance + inverse dynamics",
                           "bandwidth_hz": self.gains.bandwidth_hz,
                           "damping_ratio": self.gains.damping_ratio,
                           "measured_load_feedforward": self.gains.measured_load_feedforward,
                           "torque_saturated": record.torque_saturated},
            "tissue_model": self.tissue,
        })
        return record
