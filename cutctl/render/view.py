"""Interactive replay of a run in MuJoCo's passive viewer (needs a display).

The viewer shows the render model (``build_scene(visual=True)``); this loop sets
``qpos`` from the log at the sample for the current replay time
t = t_0 + speed · (wall time since start, minus the time spent paused), refreshes
the kerf and force arrow in the viewer's ``user_scn`` and the HUD text
(``Handle.set_texts``), and calls ``sync`` at about 60 Hz. Keys: space pauses and
resumes; right/left arrows jump 1 s forward/back (scrubbing works while paused);
closing the window ends the replay.
"""

from __future__ import annotations

import threading
import time

import numpy as np

from cutctl.render.hud import hud_text
from cutctl.render.kerf import (
    KERF_HALF_WIDTH_M,
    KERF_RGBA,
    add_box_polyline,
    kerf_path,
)
from cutctl.render.renderer import add_force_arrow
from cutctl.render.replay import Replay
from cutctl.robot.scene import build_scene

KEY_SPACE, KEY_RIGHT, KEY_LEFT = 32, 262, 263  # GLFW key codes
STEP_S = 1.0  # [s] jump of the arrow keys
SYNC_PERIOD_S = 1.0 / 60.0  # [s]
CAMERA_HOLD_S = 3.0  # [s] of wall time the start camera is re-applied


class _Clock:
    """Replay time with pause and jumps: t = offset + speed · (running wall time)."""

    def __init__(self, t_start: float, t_end: float, speed: float) -> None:
        self.t_start, self.t_end, self.speed = t_start, t_end, speed
        self.paused = False
        self._base = t_start
        self._since = time.perf_counter()

    def now(self) -> float:
        if self.paused:
            return self._base
        return min(self.t_end, self._base + self.speed * (time.perf_counter() - self._since))

    def _rebase(self, value: float) -> None:
        self._base = float(np.clip(value, self.t_start, self.t_end))
        self._since = time.perf_counter()

    def key(self, keycode: int) -> None:
        if keycode == KEY_SPACE:
            self._rebase(self.now())
            self.paused = not self.paused
        elif keycode in (KEY_RIGHT, KEY_LEFT):
            self._rebase(self.now() + (STEP_S if keycode == KEY_RIGHT else -STEP_S))

    def restart(self) -> None:
        self._rebase(self.t_start)


def display_reachable() -> bool:
    """Whether GLFW can start on the current display (checked before the viewer, which
    exits the whole process when it cannot)."""
    import warnings

    try:
        import glfw
    except ImportError:
        return False
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ok = bool(glfw.init())
    if ok:
        glfw.terminate()
    return ok


def view_replay(replay: Replay, speed: float = 1.0, loop: bool = False) -> None:
    """Open the passive viewer and replay until the window is closed (or the end)."""
    import mujoco.viewer

    scene = build_scene(config=replay.scene_config, visual=True)
    model, data = scene.model, mujoco.MjData(scene.model)
    kerf = kerf_path(replay.pose[:, :3], replay.in_tissue)
    clock = _Clock(float(replay.t[0]), float(replay.t[-1]), speed)
    threads_before = set(threading.enumerate())
    with mujoco.viewer.launch_passive(model, data, key_callback=clock.key,
                                      show_left_ui=False, show_right_ui=False) as handle:
        viewer_threads = set(threading.enumerate()) - threads_before
        launched = time.perf_counter()
        while handle.is_running():
            now = clock.now()
            index = int(np.clip(np.searchsorted(replay.t, now), 0, len(replay.t) - 1))
            with handle.lock():
                if time.perf_counter() - launched < CAMERA_HOLD_S:
                    # The "overview" camera, held while the viewer loads the model (which
                    # resets its camera); then the user may switch (Tab, mouse).
                    handle.cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
                    handle.cam.fixedcamid = model.camera("overview").id
                data.qpos[scene.qpos_adr] = replay.q[index]
                mujoco.mj_forward(model, data)  # the viewer copies the whole state
                user = handle.user_scn
                user.ngeom = 0
                for line in kerf.world_polylines_at(index, scene.config):
                    add_box_polyline(user, line, KERF_HALF_WIDTH_M, KERF_RGBA)
                if replay.force is not None:
                    add_force_arrow(user, scene, data, replay.force[index])
            labels, values = hud_text(replay, index)
            if clock.paused:
                labels, values = labels + "\n", values + "\n(paused)"
            # Outside the lock: set_texts under it freezes the viewer's scene.
            handle.set_texts((mujoco.mjtFontScale.mjFONTSCALE_150,
                              mujoco.mjtGridPos.mjGRID_TOPLEFT, labels, values))
            handle.sync()
            if now >= clock.t_end and not clock.paused:
                if not loop:
                    time.sleep(0.5)
                    break
                clock.restart()
            time.sleep(SYNC_PERIOD_S)
    # The viewer runs in a daemon thread: let it tear its window down before the
    # interpreter exits (exiting under it crashes the process).
    for thread in viewer_threads:
        thread.join(timeout=5.0)
