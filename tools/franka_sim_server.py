"""Start franka-sim 1.1.7 as an FR3 on loopback that aborts motions as the robot's reflexes do.

franka-sim (PyPI ``franka-sim==1.1.7``) serves the FR3's FCI (libfranka >= 0.10, TCP
command port 1337, UDP state at 1 kHz) over a MuJoCo FR3 stepped at 1 ms in real time,
with gravity compensated by MuJoCo's per-body ``gravcomp`` (torque mode passes the
client's torque through unchanged, clamped at the FR3's torque limits, as the FCI does).
Here it runs with ``enforce_motion_limits`` (a command or a measured signal that breaks
the FCI's position/velocity/acceleration/jerk/torque/torque-rate limits aborts the motion
with libfranka's reflex error) and ``enforce_comm_constraints`` (a run of lost command
cycles aborts it with ``communication_constraints_violation``), and without its gripper.

It runs in its own virtual environment (its pins conflict with the project's), so this
script imports nothing from cutctl. Offline, the MJCF is franky-sim's FR3
(``franky_sim/assets/fr3.xml``, the Menagerie FR3 with its joint damping, armature and
Coulomb friction), copied into a temporary directory with its ``meshdir`` set to the
absolute ``assets/meshes`` (the installed file is never edited) and handed to franka-sim
through ``$FR3_MJCF``. ``--assets`` names that folder; the caller's Python finds it with
``python -c 'import franky_sim, pathlib; print(pathlib.Path(franky_sim.__file__).parent
/ "assets")'``.

Address. Only one server can bind the FCI's TCP port on one address, and franky-sim binds
the first free 127.x.y.z itself. Without ``--host`` this takes the first 127.0.0.z
(z = 1..254) whose port 1337 is free, so it coexists with franky-sims started before or
after it (franky-sim skips an address whose port is taken). Once listening it prints one
line, ``franka-sim listening on 'HOST'``, which ``.ci/run`` and ``tests/fci/conftest.py``
wait for. SIGINT or SIGTERM stops it cleanly (sockets closed, physics thread joined).

    /work/venv-franka-sim/bin/python tools/franka_sim_server.py --assets DIR [--host H]
"""

from __future__ import annotations

import argparse
import errno
import logging
import os
import re
import signal
import socket
import sys
import tempfile
import threading
from pathlib import Path
from types import FrameType

COMMAND_PORT = 1337  # franka_sim.franka_protocol.COMMAND_PORT (libfranka's kCommandPort)
ANNOUNCE = "franka-sim listening on '{host}'"


def patched_mjcf(assets: Path, directory: Path) -> Path:
    """A copy of ``assets/fr3.xml`` in ``directory`` whose meshdir is ``assets/meshes``."""
    source = assets / "fr3.xml"
    meshes = (assets / "meshes").resolve()
    if not source.is_file() or not meshes.is_dir():
        raise SystemExit(f"franka_sim_server: error: no fr3.xml and meshes/ in {assets}")
    text = source.read_text(encoding="utf-8")
    patched, count = re.subn(r'meshdir="[^"]*"', f'meshdir="{meshes}"', text, count=1)
    if count != 1:
        raise SystemExit(f"franka_sim_server: error: {source} has no meshdir attribute")
    target = directory / "fr3.xml"
    target.write_text(patched, encoding="utf-8")
    return target


def port_free(host: str, port: int = COMMAND_PORT) -> bool:
    """Whether TCP ``host:port`` can be bound now (no SO_REUSEPORT: a listener blocks it)."""
    probe = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    try:
        probe.bind((host, port))
    except OSError as exc:
        if exc.errno in (errno.EADDRINUSE, errno.EADDRNOTAVAIL):
            return False
        raise
    finally:
        probe.close()
    return True


def first_free_host() -> str:
    """The first 127.0.0.z (z = 1..254) whose FCI command port is free."""
    for z in range(1, 255):
        host = f"127.0.0.{z}"
        if port_free(host):
            return host
    raise SystemExit("franka_sim_server: error: no free 127.0.0.z for port 1337")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--assets", type=Path, required=True,
                        help="franky_sim/assets (fr3.xml and meshes/)")
    parser.add_argument("--host", default=None, help="loopback address (default: first free)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, stream=sys.stderr,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    # The reflex aborts are the point of this server: keep its motion-limit reports.
    logging.getLogger("franka_sim").setLevel(logging.INFO)
    logging.getLogger("franka_sim.robot_state").setLevel(logging.WARNING)
    for handler in logging.getLogger().handlers:  # the accept loop's 1 s idle ticks
        handler.addFilter(lambda record: "ready for new client" not in record.getMessage())
    with tempfile.TemporaryDirectory(prefix="franka-sim-mjcf-") as tmp:
        os.environ["FR3_MJCF"] = str(patched_mjcf(args.assets, Path(tmp)))
        host = args.host or first_free_host()
        from franka_sim import FrankaSimServer  # after FR3_MJCF is set

        server = FrankaSimServer(host=host, enable_gripper=False,
                                 enforce_motion_limits=True, enforce_comm_constraints=True)

        def stop(signum: int, frame: FrameType | None) -> None:
            threading.Thread(target=server.stop, daemon=True).start()

        signal.signal(signal.SIGTERM, stop)
        signal.signal(signal.SIGINT, stop)

        def announce() -> None:  # once bound and the physics loop runs (1 ms steps)
            while not (server.server_socket is not None
                       and getattr(server.physics_sim, "running", False)):
                threading.Event().wait(0.05)
            print(ANNOUNCE.format(host=host), flush=True)

        threading.Thread(target=announce, daemon=True).start()
        try:
            server.start()  # blocks: the physics loop runs in this thread until stop()
        finally:
            server.stop()


if __name__ == "__main__":
    main()
