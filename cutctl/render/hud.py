"""The heads-up display of a frame: time, phase, rho and seed, force, tracking error.

Drawn by MuJoCo (``mjr_overlay``, two columns in the top-left corner, its own
fonts, scaled with the frame height); this module only composes the text and the
frame's user geoms (:class:`cutctl.render.renderer.FrameOverlay`).
"""

from __future__ import annotations

from cutctl.render.kerf import KerfPath
from cutctl.render.renderer import ARROW_M_PER_N, FrameOverlay, RunRenderer
from cutctl.render.replay import Replay


def hud_text(replay: Replay, index: int) -> tuple[str, str]:
    """(labels, values) of the HUD at log sample ``index``."""
    error = replay.tracking_error_mm(index)
    rho = "-" if replay.rho is None else f"{replay.rho:g}"
    seed = "-" if replay.seed is None else str(replay.seed)
    labels = ["time", "phase", "rho, seed", "|F|", "error"]
    values = [f"{replay.t[index]:6.2f} / {replay.t[-1]:.2f} s",
              replay.phase_label(index),
              f"{rho}, {seed}",
              f"{replay.force_magnitude(index):5.2f} N" if replay.force is not None else "-",
              f"{error:6.3f} mm" if error is not None else "-"]
    return "\n".join(labels), "\n".join(values)


def frame_overlay(replay: Replay, index: int, kerf: KerfPath, renderer: RunRenderer,
                  caption: str = "") -> FrameOverlay:
    """Everything drawn over the robot at log sample ``index``."""
    labels, values = hud_text(replay, index)
    notes = [caption] if caption else []
    if replay.force is not None:
        notes.append(f"force arrow {ARROW_M_PER_N * 1e3:g} mm/N")
    if not replay.measured:
        notes.append("reference q_ref (run refused: not executed)")
    return FrameOverlay(
        kerf_lines=renderer.kerf_world(kerf, index),
        force_blade=None if replay.force is None else replay.force[index],
        hud_labels=labels, hud_values=values, caption="   ".join(notes))
