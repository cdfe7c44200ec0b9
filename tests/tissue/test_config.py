"""Loading robots/tissue.toml: the shipped file, the three kinds, errors naming the key."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from cutctl import paths
from cutctl.errors import ConfigError
from cutctl.sim.tissue.base import BladeState, PhantomGeometry
from cutctl.sim.tissue.config import (
    DEFAULT_TISSUE_PATH,
    TissueConfig,
    load_tissue_config,
    load_tissue_model,
)
from cutctl.sim.tissue.cutting import CuttingModel
from cutctl.sim.tissue.null import NoTissueModel
from cutctl.sim.tissue.viscoelastic import ViscoelasticModel

INSIDE = BladeState(0.0, np.array([0.0, 0.0, -0.003]), np.eye(3), np.array([0.01, 0.0, 0.0]),
                    np.zeros(3))


def test_default_path_is_in_robots() -> None:
    assert DEFAULT_TISSUE_PATH == paths.ROBOTS_DIR / "tissue.toml"
    assert DEFAULT_TISSUE_PATH.is_file()


def test_shipped_config(config: TissueConfig) -> None:
    assert config.phantom == PhantomGeometry(0.120, 0.080, 0.010)
    assert config.cutting.kerf_half_width_cells == 1
    assert isinstance(config.cutting.fracture_toughness, float)


def test_kinds() -> None:
    assert isinstance(load_tissue_model(), CuttingModel)
    assert isinstance(load_tissue_model("viscoelastic"), ViscoelasticModel)
    none = load_tissue_model("none", Path("/nonexistent.toml"))  # needs no file
    assert isinstance(none, NoTissueModel)
    w = none.wrench(INSIDE, 0.001)
    assert not w.in_tissue and not w.force.any() and not w.torque.any()
    for kind in ("cutting", "viscoelastic"):
        assert load_tissue_model(kind).wrench(INSIDE, 0.001).in_tissue


def test_unknown_kind() -> None:
    with pytest.raises(ConfigError, match="kind 'fem'"):
        load_tissue_model("fem")


def shipped_text() -> str:
    return DEFAULT_TISSUE_PATH.read_text()


@pytest.mark.parametrize(("edit", "message"), [
    (("fracture_toughness = 800.0", "fracture_toughness = -1.0"),
     r"cutting\.fracture_toughness must be >= 0"),
    (("relaxation_time = 0.030", "relaxation_time = 0.0"), r"cutting\.relaxation_time must be > 0"),
    (("relaxation_time = 0.030", 'relaxation_time = "fast"'),
     r"cutting\.relaxation_time must be a number"),
    (("wall_damping = 2500.0", "wall_damping = true"), r"cutting\.wall_damping must be a number"),
    (("wall_damping = 2500.0", "wall_damping = nan"), r"cutting\.wall_damping must be finite"),
    (("kerf_half_width_cells = 1", "kerf_half_width_cells = 1.5"),
     r"cutting\.kerf_half_width_cells must be an integer"),
    (("kerf_lookahead = 0.00075", "kerf_lookahead_mm = 0.75"),
     r"unknown key cutting\.kerf_lookahead_mm"),
    (("support_stiffness = 330.0", ""), r"missing key viscoelastic\.support_stiffness"),
    (("length = 0.120", "length = 0.0"), r"phantom\.length must be > 0"),
    (("edge_length = 0.025", "edge_length = -0.025"), r"blade\.edge_length must be > 0"),
    (("[viscoelastic]", "[viscous]"), r"unknown table \[viscous\]"),
    (("[heterogeneity]", "[heterogenity]"), r"unknown table \[heterogenity\]"),
    # (value-free edits: the calibrated values may change; the old value becomes a comment)
    (("stick_slip_length = ", "# "), r"missing key heterogeneity\.stick_slip_length"),
    (("toughness_cv = ", "toughness_cv = -0.25 # "), r"heterogeneity\.toughness_cv must be >= 0"),
    (("mean_toughness = ", "# "), r"missing key heterogeneity\.mean_toughness"),
    (("field_cell = ", 'field_cell = "fine" # '), r"heterogeneity\.field_cell must be a number"),
    (("[cutting]", "[cutting"), r"not valid TOML"),
])
def test_bad_values_name_the_key(tmp_path: Path, edit: tuple[str, str], message: str) -> None:
    old, new = edit
    text = shipped_text()
    assert old in text
    path = tmp_path / "tissue.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(ConfigError, match=message):
        load_tissue_model("cutting", path)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such file"):
        load_tissue_config(tmp_path / "absent.toml")


def test_integer_values_are_accepted_as_floats(tmp_path: Path) -> None:
    path = tmp_path / "tissue.toml"
    path.write_text(shipped_text().replace("fracture_toughness = 800.0",
                                           "fracture_toughness = 800"))
    config = load_tissue_config(path)
    assert isinstance(config.cutting.fracture_toughness, float)
    assert config.cutting.fracture_toughness == 800.0


def test_parameters_built_in_code_are_checked_too(config: TissueConfig) -> None:
    import dataclasses

    with pytest.raises(ConfigError, match=r"cutting\.friction_coefficient"):
        dataclasses.replace(config.cutting, friction_coefficient=-0.1)
