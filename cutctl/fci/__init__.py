"""Execution on a real Franka through the Franka Control Interface (FCI).

The ``fci`` executor (:class:`cutctl.fci.executor.FciExecutor`) takes the joint
reference the pipeline has planned, solved and checked, and runs it at the robot's
1 kHz cycle: a slow jerk-limited approach from wherever the robot stands to the
reference's start (:mod:`cutctl.fci.approach`), then the excision, either as joint
positions for the robot's own joint impedance controller or as torques from cutctl's
joint impedance law (:mod:`cutctl.fci.control`). The payload and collision thresholds
(:mod:`cutctl.fci.payload`) are set before anything moves; connection and real-time
refusals are one line each (:mod:`cutctl.fci.connection`). One client per robot
generation drives the 1 kHz loop (:mod:`cutctl.fci.client`): a Panda/FER through
panda-python (libfranka 0.9.2; ``pip install -e ".[panda]"``,
:mod:`cutctl.fci.client_panda_py`), an FR3 through pylibfranka (libfranka 0.21;
``pip install -e ".[robot]"``, :mod:`cutctl.fci.client_pylibfranka`); each is imported
only when its robot is used. A wrist F/T sensor (``--ft``) is read in its own thread
(:mod:`cutctl.fci.force`, :mod:`cutctl.ft`).

The phantom is found by touch (``cutctl register``, :mod:`cutctl.fci.register`): the
blade tip at rest on marked points (:mod:`cutctl.fci.capture`), fitted to the marks'
design (:mod:`cutctl.fci.registration`).

This package's ``__init__`` imports nothing, so that the
command line (:mod:`cutctl.fci.cli`) registers its flags without loading the executor.
"""
