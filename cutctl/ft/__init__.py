"""Force/torque sources for a run on a real robot (``--ft SPEC``), and the tool load.

A source streams wrenches in its own thread (:mod:`cutctl.ft.source`): an ATI Net F/T
over RDT (:mod:`cutctl.ft.netft`, pynetft), a Bota Systems sensor (:mod:`cutctl.ft.bota`,
bota-driver), or the Franka's own external-wrench estimate (``franka``: coarse, read from
the robot state by the executor itself). The executor's 1 kHz tick copies the latest
sample (wrench, sequence, receive time) into preallocated arrays and stops the motion if
the sample is too old (:class:`cutctl.ft.source.SampleLog`). After the motion the raw
wrenches are tared at the hover pose, freed of the tool's weight and moved to the blade
frame (:mod:`cutctl.ft.wrench`); the tool's mass and centre of mass come from
``cutctl ft-calibrate`` (:mod:`cutctl.ft.toolload`).

Base layer beside ``robot``: imports only base modules, so ``sim`` and ``fci`` can both
use it. The drivers are optional (``pip install -e ".[ft]"``) and imported on use.
"""
