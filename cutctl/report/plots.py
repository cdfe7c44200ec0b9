"""The execution figures of a log (matplotlib on Agg, :mod:`cutctl.plotting`), as PNG,
PDF or SVG.

Plots are drawn from every ``stride``-th sample (default: 20 ms); error maxima are
computed on the full-rate data elsewhere (report.json). A refused run's log (the IK part
only) gives the same figures without the simulated curves, with the refusal marked: a
red line at its time and, shaded, the approach to its cause from the divergence onset.
``margins`` shows the reach margins along q_ref (:mod:`cutctl.robot.reach`).

The five figures are :data:`PLOT_NAMES` with the format's suffix (:func:`plot_files`).
Speed, for the figures drawn after every run (tools/bench_figures.py prints the
figures): one Figure per layout and process, laid out ahead in the figure worker
(:func:`lay_out_ahead`) and cleared for a later call (its canvas reused), the layouts
fixed fractions (``subplots_adjust``, no ``tight_layout``), the spans without edges, the
log axes without minor ticks, and a PNG is rendered by Agg and encoded by
:mod:`cutctl.png` on a thread (zlib releases the GIL) while the next figure is drawn.
:func:`warm_up` imports matplotlib and draws one small figure with every kind of artist
and text, so that fonts, the text layout and the mathtext parser (the log axes' 10^k
labels) are loaded: ``cutctl execute`` calls it in its figure worker
(:mod:`cutctl.execute.figure_worker`) while the run goes on.
"""

from __future__ import annotations

import threading
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from cutctl.plotting import DEFAULT_FORMAT, PNG_COMPRESS_LEVEL, figure_name, new_figure, render_rgb
from cutctl.report.errors import pose_errors
from cutctl.robot.limits import PANDA_JOINT_LIMITS
from cutctl.robot.thresholds import (
    FULL_EXTENSION_MARGIN_M,
    JOINT_LIMIT_WITHIN_RAD,
    SINGULAR_SIGMA_M,
)
from cutctl.spatial import quaternion_to_euler

PLOT_NAMES = ("blade_pose", "tracking_error", "joints", "force", "margins")
PLOT_STRIDE = 20  # the figures draw every 20th sample (20 ms at 1 kHz)
PLOT_DPI = 90.0  # [px/in] of a PNG
# The log arrays the figures read (each (N, ...) along the log's t).
PLOT_LOG_KEYS = ("t", "in_tissue", "pose_cmd", "pose_ik", "pose_sim", "q_ref", "qd_ref",
                 "q", "qd", "force", "torque", "sigma_min", "reach_margin",
                 "joint_limit_margin")
TAB10 = tuple(f"C{i}" for i in range(10))  # matplotlib's default colour cycle


def plot_files(fmt: str = DEFAULT_FORMAT) -> tuple[str, ...]:
    """The five figures' file names in format ``fmt`` (:data:`cutctl.plotting.FIGURE_FORMATS`)."""
    return tuple(figure_name(name, fmt) for name in PLOT_NAMES)


PLOT_FILES = plot_files()  # as PNG


# Each figure's grid of axes (rows, columns) and size [in]; every grid shares its x axis.
FIGURE_LAYOUTS: dict[str, tuple[int, int, tuple[float, float]]] = {
    "blade_pose": (3, 2, (11, 7)), "tracking_error": (2, 1, (10, 6)),
    "joints": (2, 1, (10, 7)), "force": (2, 1, (10, 6)), "margins": (3, 1, (10, 7)),
}

_FIGURES: dict[str, tuple[Any, Any, bool]] = {}  # name: (figure, axes, unused) per process


def _new_layout(name: str) -> tuple[Any, Any]:
    rows, columns, size = FIGURE_LAYOUTS[name]
    figure = new_figure(size, PLOT_DPI)
    return figure, figure.subplots(rows, columns, sharex=True, squeeze=True)


def lay_out_ahead(names: Collection[str] = PLOT_NAMES) -> None:
    """Make the axes of the figures ``names`` (of :data:`PLOT_NAMES`) now (the tick and
    text artists of every axis), to be drawn into by the next :func:`plot_execution` of
    this process. For the figure worker, while the run goes on."""
    for name in names:
        if name not in _FIGURES or not _FIGURES[name][2]:
            _FIGURES[name] = (*_new_layout(name), True)


def _layout(name: str) -> tuple[Any, Any]:
    """(figure, axes) of ``name`` laid out per :data:`FIGURE_LAYOUTS`: the one made
    ahead if unused, else that layout's figure of this process cleared and laid out
    again (one figure per layout, its canvas reused)."""
    if name in _FIGURES:
        figure, axes, unused = _FIGURES[name]
        if not unused:
            rows, columns, _ = FIGURE_LAYOUTS[name]
            figure.clear()
            axes = figure.subplots(rows, columns, sharex=True, squeeze=True)
    else:
        figure, axes = _new_layout(name)
    _FIGURES[name] = (figure, axes, False)
    return figure, axes


class FigureWriter:
    """Writes the figures of one call: a PNG is rendered here and encoded and written on
    a thread (while the next figure is drawn), a PDF or SVG is written here. Leaving the
    ``with`` block waits for every write and raises the first one's error; each file is
    written atomically, and nothing is still being written once the block is left.

    Args:
        fmt: One of :data:`cutctl.plotting.FIGURE_FORMATS`.
    """

    def __init__(self, fmt: str = DEFAULT_FORMAT) -> None:
        self.fmt = fmt
        self._threads: list[threading.Thread] = []
        self._errors: list[BaseException] = []

    def submit(self, figure: Any, out_dir: Path, name: str) -> Path:
        """Write ``figure`` as ``name`` (a stem of :data:`PLOT_NAMES`) in ``out_dir``."""
        from cutctl.plotting import save_figure
        from cutctl.png import save_png

        path = out_dir / figure_name(name, self.fmt)
        if self.fmt != "png":
            save_figure(figure, path)
            return path
        pixels = render_rgb(figure)

        def write() -> None:
            try:
                save_png(path, pixels, PNG_COMPRESS_LEVEL)
            except BaseException as exc:  # raised again by __exit__
                self._errors.append(exc)

        thread = threading.Thread(target=write, name="cutctl-png", daemon=True)
        thread.start()
        self._threads.append(thread)
        return path

    def __enter__(self) -> FigureWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        for thread in self._threads:
            thread.join()
        if self._errors and exc[0] is None:
            raise self._errors[0]


def _shade_tissue(ax: Any, t: np.ndarray, in_tissue: np.ndarray) -> None:
    if in_tissue.size == 0 or not in_tissue.any():
        return
    edges = np.flatnonzero(np.diff(np.r_[0, in_tissue.astype(int), 0]))
    for start, stop in zip(edges[::2], edges[1::2], strict=True):
        ax.axvspan(t[start], t[min(stop, len(t)) - 1], color="tab:red", alpha=0.08, lw=0)


def _mark_refusal(ax: Any, refusal: Mapping[str, Any] | None, label: bool = False) -> None:
    """Red line at the refusal, its cause's approach shaded from the divergence onset."""
    if not refusal:
        return
    time_s = float(refusal["time_s"])
    onset = refusal.get("onset_s")
    if onset is not None and float(onset) < time_s:
        ax.axvspan(float(onset), time_s, color="tab:orange", alpha=0.15, lw=0,
                   label="IK diverging (consequences)" if label else None)
    ax.axvline(time_s, color="tab:red", lw=1.2, ls="-",
               label=f"refused: {refusal.get('label', 'refused')}" if label else None)


def plot_execution(log: Mapping[str, np.ndarray], out_dir: Path, stride: int = PLOT_STRIDE,
                   refusal: Mapping[str, Any] | None = None, fmt: str = DEFAULT_FORMAT,
                   names: Collection[str] = PLOT_NAMES) -> list[Path]:
    """Write the execution figures into ``out_dir``; returns their paths.

    Args:
        log: The log arrays (a refused run's has the IK keys only).
        out_dir: Directory of the figures.
        stride: Plot every ``stride``-th sample.
        refusal: ``{"time_s", "onset_s", "label"}`` of a refusal to mark, or None.
        fmt: File format, one of :data:`cutctl.plotting.FIGURE_FORMATS`.
        names: The figures (of :data:`PLOT_NAMES`) to draw; each is drawn the same
            whichever others are drawn with it (the figure worker shares them out
            between two processes).
    """
    with FigureWriter(fmt) as writer:
        return _draw_figures(log, out_dir, stride, refusal, writer, frozenset(names))


def _draw_figures(log: Mapping[str, np.ndarray], out_dir: Path, stride: int,
                  refusal: Mapping[str, Any] | None, writer: FigureWriter,
                  names: frozenset[str]) -> list[Path]:
    s = slice(None, None, stride)
    t = log["t"][s]
    in_tissue = log["in_tissue"][s] if "in_tissue" in log else np.zeros(len(t), bool)
    written: list[Path] = []
    sources = [(k, lbl, st) for k, lbl, st in (("pose_cmd", "commanded", "-"),
                                               ("pose_ik", "IK", "--"),
                                               ("pose_sim", "simulated", ":")) if k in log]

    # 1. Blade position and orientation.
    if "blade_pose" in names:
        fig, axes = _layout("blade_pose")
        for key, label, style in sources:
            pose = log[key][s]
            roll, pitch, yaw = quaternion_to_euler(pose[:, 3:])
            for i, axis in enumerate("xyz"):
                axes[i, 0].plot(t, pose[:, i] * 1e3, style, label=label, lw=1)
                axes[i, 0].set_ylabel(f"{axis} [mm]")
            for i, (name, angle) in enumerate((("roll", roll), ("pitch", pitch), ("yaw", yaw))):
                axes[i, 1].plot(t, np.degrees(angle), style, label=label, lw=1)
                axes[i, 1].set_ylabel(f"{name} [deg]")
        for ax in axes.ravel():
            _shade_tissue(ax, t, in_tissue)
            _mark_refusal(ax, refusal)
        axes[0, 0].legend(loc="best", fontsize=8)
        axes[0, 0].set_title("blade tip position (phantom frame)")
        axes[0, 1].set_title("blade orientation R = Rz(yaw) Ry(pitch) Rx(roll)")
        axes[-1, 0].set_xlabel("t [s]")
        axes[-1, 1].set_xlabel("t [s]")
        fig.subplots_adjust(left=0.08, right=0.98, top=0.95, bottom=0.07, wspace=0.25, hspace=0.12)
        written.append(writer.submit(fig, out_dir, "blade_pose"))

    # 2. Tracking errors.
    if "tracking_error" in names:
        fig, axes = _layout("tracking_error")
        for key, label in (("pose_ik", "IK vs commanded"), ("pose_sim", "simulated vs commanded")):
            if key not in log:
                continue
            errors = pose_errors(log["pose_cmd"][s], log[key][s])
            axes[0].semilogy(t, np.maximum(errors.position * 1e3, 1e-9), label=label, lw=1)
            axes[1].semilogy(t, np.maximum(np.degrees(errors.orientation), 1e-9), label=label, lw=1)
        axes[0].axhline(0.1, color="k", ls=":", lw=0.8, label="0.1 mm (Panda repeatability)")
        for i, ax in enumerate(axes):
            _mark_refusal(ax, refusal, label=i == 0)
        axes[0].set_ylabel("position error [mm]")
        axes[1].set_ylabel("orientation error [deg]")
        axes[1].set_xlabel("t [s]")
        axes[0].legend(fontsize=8)
        for ax in axes:
            _shade_tissue(ax, t, in_tissue)
        axes[0].set_title("blade tracking error (shaded: blade in tissue)")
        fig.subplots_adjust(left=0.09, right=0.98, top=0.94, bottom=0.08, hspace=0.1)
        written.append(writer.submit(fig, out_dir, "tracking_error"))

    # 3. Joints against their limits, as fractions of the limits (1 = at the limit).
    if "joints" in names:
        limits = PANDA_JOINT_LIMITS
        fig, axes = _layout("joints")
        for j in range(7):
            colour = TAB10[j % len(TAB10)]
            if "q_ref" in log:
                axes[0].plot(t, (log["q_ref"][s, j] - limits.q_center[j]) / limits.q_half_range[j],
                             color=colour, lw=1, label=f"joint {j + 1}")
                axes[1].plot(t, log["qd_ref"][s, j] / limits.qd_max[j], color=colour, lw=1,
                             label=f"joint {j + 1}")
            if "q" in log:
                axes[0].plot(t, (log["q"][s, j] - limits.q_center[j]) / limits.q_half_range[j],
                             ":", color=colour, lw=1)
                axes[1].plot(t, log["qd"][s, j] / limits.qd_max[j], ":", color=colour, lw=1)
        for i, ax in enumerate(axes):
            ax.axhline(1.0, color="r", lw=1)
            ax.axhline(-1.0, color="r", lw=1)
            ax.set_ylim(-1.1, 1.1)
            _shade_tissue(ax, t, in_tissue)
            _mark_refusal(ax, refusal, label=i == 1)
        if refusal:  # a legend of the refusal marks alone (the joints have theirs above)
            handles, labels = axes[1].get_legend_handles_labels()
            marks = [(h, lbl) for h, lbl in zip(handles, labels, strict=True)
                     if not lbl.startswith("joint")]
            axes[1].legend([h for h, _ in marks], [lbl for _, lbl in marks], fontsize=7,
                           loc="lower left")
        axes[0].set_ylabel("(q - q_mid) / half range")
        axes[1].set_ylabel("qd / qd_max")
        axes[1].set_xlabel("t [s]")
        axes[0].legend(fontsize=7, ncol=7, loc="lower center")
        axes[0].set_title("joint positions and velocities against the Franka limits (red); "
                          + ("solid q_ref, dotted simulated" if "q" in log
                             else "q_ref (nothing simulated)"))
        fig.subplots_adjust(left=0.09, right=0.98, top=0.94, bottom=0.08, hspace=0.12)
        written.append(writer.submit(fig, out_dir, "joints"))

    # 4. Sensor force and torque.
    if "force" in log and "force" in names:
        fig, axes = _layout("force")
        for i, axis in enumerate("xyz"):
            axes[0].plot(t, log["force"][s, i], lw=1, label=f"F{axis}")
            axes[1].plot(t, log["torque"][s, i], lw=1, label=f"T{axis}")
        axes[0].plot(t, -log["force"][s, 0], color="k", lw=0.8, alpha=0.6,
                     label="cutting resistance (-Fx)")
        axes[0].set_ylabel("force [N] (blade frame)")
        axes[1].set_ylabel("torque [N m] (blade axes)")
        axes[1].set_xlabel("t [s]")
        for ax in axes:
            _shade_tissue(ax, t, in_tissue)
            ax.legend(fontsize=8, ncol=4)
        axes[0].set_title("force/torque sensor at the scalpel mount (tool load compensated)")
        fig.subplots_adjust(left=0.09, right=0.98, top=0.94, bottom=0.08, hspace=0.1)
        written.append(writer.submit(fig, out_dir, "force"))

    # 5. Reach margins along q_ref.
    if "sigma_min" in log and "margins" in names:
        written.append(_plot_margins(log, s, t, in_tissue, refusal, out_dir, writer))
    return written


def _plot_margins(log: Mapping[str, np.ndarray], s: slice, t: np.ndarray,
                  in_tissue: np.ndarray, refusal: Mapping[str, Any] | None, out_dir: Path,
                  writer: FigureWriter) -> Path:
    fig, axes = _layout("margins")
    for ax, key, scale, threshold, label in (
            (axes[0], "sigma_min", 1.0, SINGULAR_SIGMA_M,
             "manipulability\nsigma_min(J) [m/rad]"),
            (axes[1], "reach_margin", 1e3, FULL_EXTENSION_MARGIN_M * 1e3,
             "reach margin\nd_max - d [mm]"),
            (axes[2], "joint_limit_margin", 1.0, JOINT_LIMIT_WITHIN_RAD,
             "joint-limit margin\n[rad]")):
        ax.plot(t, log[key][s] * scale, lw=1)
        ax.axhline(threshold, color="r", lw=1, ls="--", label="diagnosis threshold")
        ax.set_ylim(bottom=0.0)
        ax.set_ylabel(label)
        _shade_tissue(ax, t, in_tissue)
        _mark_refusal(ax, refusal, label=ax is axes[0])
    axes[0].legend(fontsize=8, loc="best")
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title("reach margins along q_ref (rotation rows of J scaled by 0.1 m)")
    fig.subplots_adjust(left=0.11, right=0.98, top=0.94, bottom=0.08, hspace=0.12)
    return writer.submit(fig, out_dir, "margins")


def warm_up(names: Collection[str] = PLOT_NAMES) -> None:
    """Import matplotlib and load what the first figure would: the fonts at every size
    the figures use, the text layout, the mathtext parser (a log axis' 10^k labels), one
    small figure with each kind of artist (dashes, a span, a log axis, a legend) drawn
    into memory and encoded (:mod:`cutctl.png`), then the figures ``names`` laid out
    (:func:`lay_out_ahead`); writes nothing. For :mod:`cutctl.execute.figure_worker`,
    which calls it while the run goes on."""
    from cutctl.png import encode_png

    figure, (top, bottom) = _new_layout("tracking_error")
    top.plot([0.0, 1.0], [0.0, 1.0], "--", lw=1, label="warm-up")
    top.plot([0.0, 1.0], [1.0, 0.0], ":", lw=1)
    top.axvspan(0.2, 0.4, color="tab:red", alpha=0.08, lw=0)
    top.axhline(0.5, color="r", lw=1)
    top.set_title("warm-up")
    top.legend(fontsize=8, loc="best")
    bottom.semilogy([0.0, 1.0], [1e-3, 1.0], lw=1, label="warm-up")
    bottom.legend(fontsize=7, ncol=2, loc="lower center")
    bottom.set_ylabel("warm-up [mm]\n[rad]")
    bottom.set_xlabel("t [s]")
    figure.subplots_adjust(left=0.09, right=0.98, top=0.94, bottom=0.08, hspace=0.1)
    encode_png(render_rgb(figure))
    lay_out_ahead(names)
