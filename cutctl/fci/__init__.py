"""Execution on a real Franka through the Franka Control Interface (pylibfranka).

The ``fci`` executor (:class:`cutctl.fci.executor.FciExecutor`) takes the joint
reference the pipeline has planned, solved and checked, and runs it at the robot's
1 kHz cycle: a slow jerk-limited approach from wherever the robot stands to the
reference's start (:mod:`cutctl.fci.approach`), then the excision, either as joint
positions for the robot's own joint impedance controller or as torques from cutctl's
joint impedance law (:mod:`cutctl.fci.control`). The payload and collision thresholds
(:mod:`cutctl.fci.payload`) are set before anything moves; connection and real-time
refusals are one line each (:mod:`cutctl.fci.connection`).

The phantom is found by touch (``cutctl register``, :mod:`cutctl.fci.register`): the
blade tip at rest on marked points (:mod:`cutctl.fci.capture`), fitted to the marks'
design (:mod:`cutctl.fci.registration`).

pylibfranka is an optional dependency (``pip install -e ".[robot]"``); it is imported
only when a robot is used. This package's ``__init__`` imports nothing, so that the
command line (:mod:`cutctl.fci.cli`) registers its flags without loading the executor.
"""
