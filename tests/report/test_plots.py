"""The execution figures: every file at its size in PNG, PDF and SVG (vector, text as
text), a refused run's figures with the refusal at its time, and nothing else loaded."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from cutctl.errors import InputError
from cutctl.plotting import FIGURE_FORMATS, figure_name
from cutctl.report.plots import (
    FIGURE_LAYOUTS,
    PLOT_DPI,
    PLOT_FILES,
    PLOT_STRIDE,
    plot_execution,
    plot_files,
)
from tests.report.helpers import synthetic_log

SVG = "{http://www.w3.org/2000/svg}"


def test_every_figure_is_written_at_its_size(tmp_path: Path) -> None:
    paths = plot_execution(synthetic_log(), tmp_path)
    assert [p.name for p in paths] == list(PLOT_FILES)
    for path in paths:
        width_in, height_in = FIGURE_LAYOUTS[path.stem][2]
        with Image.open(path) as image:
            assert image.size == (round(width_in * PLOT_DPI), round(height_in * PLOT_DPI))
            pixels = np.asarray(image.convert("RGB"))
        assert (pixels < 250).any(axis=2).mean() > 0.02  # drawn on, not blank
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(PLOT_FILES)  # no temporaries


def test_svg_figures_are_vector_graphics_of_the_same_size_with_text(tmp_path: Path) -> None:
    """An SVG per figure, width and height the layout's in points (72 per inch), the
    curves as paths and the titles and labels as text elements (editable in a paper)."""
    paths = plot_execution(synthetic_log(), tmp_path, fmt="svg")
    assert [p.name for p in paths] == list(plot_files("svg"))
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(plot_files("svg"))
    for path in paths:
        root = ET.parse(path).getroot()
        assert root.tag == f"{SVG}svg"
        width_in, height_in = FIGURE_LAYOUTS[path.stem][2]
        assert float(root.attrib["width"].removesuffix("pt")) == pytest.approx(width_in * 72)
        assert float(root.attrib["height"].removesuffix("pt")) == pytest.approx(height_in * 72)
        texts = " ".join("".join(e.itertext()) for e in root.iter(f"{SVG}text"))
        assert "t [s]" in texts
        assert not list(root.iter(f"{SVG}image"))  # nothing rasterised
        assert len(list(root.iter(f"{SVG}path"))) > 10
    joints = " ".join("".join(e.itertext()) for e in
                      ET.parse(tmp_path / "joints.svg").getroot().iter(f"{SVG}text"))
    assert "joint positions and velocities against the Franka limits" in joints


def test_pdf_figures_are_whole_pdf_files_of_the_layout_size(tmp_path: Path) -> None:
    paths = plot_execution(synthetic_log(), tmp_path, fmt="pdf")
    assert [p.name for p in paths] == list(plot_files("pdf"))
    for path in paths:
        data = path.read_bytes()
        assert data.startswith(b"%PDF-") and data.rstrip().endswith(b"%%EOF")
        width_in, height_in = FIGURE_LAYOUTS[path.stem][2]
        box = f"/MediaBox [ 0 0 {width_in * 72:g} {height_in * 72:g} ]".encode()
        assert box in data


def test_an_unknown_format_is_refused() -> None:
    assert figure_name("joints.png", "svg") == "joints.svg"
    assert set(FIGURE_FORMATS) == {"png", "pdf", "svg"}
    with pytest.raises(InputError, match="--figures must be one of png, pdf, svg"):
        figure_name("joints", "jpg")


def test_refused_log_marks_the_refusal_at_its_time(tmp_path: Path) -> None:
    """A refused run's log has the IK keys only: no force figure; the refusal's red
    line is in the column its time maps to: the axes span [left, right] of the figure
    (the layout's fractions), the x view is the drawn t widened by 5 % each side
    (matplotlib's default margins)."""
    full = synthetic_log()
    log = {k: full[k] for k in ("t", "q_ref", "qd_ref", "pose_cmd", "pose_ik", "sigma_min",
                                "reach_margin", "joint_limit_margin")}
    refusal = {"time_s": 0.6, "onset_s": 0.45, "label": "reach limit"}
    paths = plot_execution(log, tmp_path, refusal=refusal)
    assert "force.png" not in {p.name for p in paths}
    assert {"joints.png", "margins.png", "tracking_error.png"} <= {p.name for p in paths}
    with Image.open(tmp_path / "margins.png") as image:
        pixels = np.asarray(image.convert("RGB")).astype(int)
    height, width = pixels.shape[:2]
    left, right, top, bottom, hspace = 0.11, 0.98, 0.94, 0.08, 0.12  # margins' layout
    cell = (top - bottom) / (3 + 2 * hspace)  # of the figure's height
    t_low, t_high = 0.0, float(full["t"][::PLOT_STRIDE][-1])  # the samples drawn
    span = t_high - t_low
    x_low, x_high = t_low - 0.05 * span, t_high + 0.05 * span
    expected = width * (left + (right - left) * (0.6 - x_low) / (x_high - x_low))
    middle_row = round(height * (1.0 - (bottom + 0.5 * cell)))  # the bottom axes: no legend
    row = pixels[middle_row]
    # tab:red (#d62728) antialiased over white or the span: red exceeds green by its
    # coverage; grey text, the blue curve, the pale span and white do not
    coverage = np.clip(row[:, 0] - row[:, 1], 0, None)
    coverage[coverage < 60] = 0
    assert coverage.sum() > 0
    centre = float((np.arange(len(row)) * coverage).sum() / coverage.sum())
    assert centre == pytest.approx(expected - 0.5, abs=1.0)


def test_the_figures_load_neither_pinocchio_nor_mujoco(tmp_path: Path) -> None:
    """In a fresh interpreter, drawing all five figures (the margins' threshold lines
    included) loads neither Pinocchio nor MuJoCo: a figure worker or ``cutctl`` caller
    without the robot models pays for neither."""
    import subprocess
    import sys

    probe = (
        "import json, sys\n"
        "from pathlib import Path\n"
        "from tests.report.helpers import synthetic_log\n"
        "from cutctl.report.plots import PLOT_FILES, plot_execution\n"
        "paths = plot_execution(synthetic_log(), Path(sys.argv[1]))\n"
        "assert sorted(p.name for p in paths) == sorted(PLOT_FILES)\n"
        "print(json.dumps(sorted(m for m in sys.modules\n"
        "                        if m.split('.')[0] in ('pinocchio', 'mujoco'))))\n")
    root = Path(__file__).resolve().parents[2]
    done = subprocess.run([sys.executable, "-c", probe, str(tmp_path)], cwd=root,
                          capture_output=True, text=True, check=True)
    assert done.stdout.strip().splitlines()[-1] == "[]"
