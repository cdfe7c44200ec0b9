"""``--ft SPEC`` parsing and the command line's refusals (exit 2, before connecting)."""

from __future__ import annotations

from pathlib import Path

import pytest

from cutctl.cli import main
from cutctl.errors import InputError
from cutctl.ft.spec import NETFT_RDT_PORT, parse_ft_spec


def test_netft_spec_with_port_and_counts() -> None:
    spec = parse_ft_spec("netft:192.168.1.10:5000,cpf=1000000,cpt=2000")
    assert (spec.kind, spec.host, spec.port, spec.cpf, spec.cpt) == (
        "netft", "192.168.1.10", 5000, 1e6, 2000.0)
    assert not spec.coarse


def test_netft_spec_defaults_to_the_box_calibration_and_rdt_port() -> None:
    spec = parse_ft_spec("netft:10.0.0.2")
    assert spec.port == NETFT_RDT_PORT and spec.cpf is None and spec.cpt is None


def test_franka_is_coarse_and_bota_needs_its_file(tmp_path: Path) -> None:
    assert parse_ft_spec("franka").coarse
    config = tmp_path / "bota.json"
    config.write_text("{}")
    assert parse_ft_spec(f"bota:{config}").config == config


@pytest.mark.parametrize("text", ["netft", "netft:", "netft:h:0", "netft:h:x", "netft:h,cpf=1",
                                  "netft:h,cpf=-1,cpt=1", "netft:h,cpf=1,cpt=1,cpf=2",
                                  "netft:h,gain=3", "bota:", "bota:/no/such.json",
                                  "franka:x", "ati:h", "netft:h:"])
def test_malformed_specs_are_usage_errors(text: str) -> None:
    with pytest.raises(InputError, match="--ft"):
        parse_ft_spec(text)


def test_ft_without_robot_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trajectory = Path(__file__).resolve().parents[2] / "trajectories" / "example.npz"
    code = main(["execute", str(trajectory), "--out", str(tmp_path / "run"),
                 "--ft", "netft:127.0.0.1"])
    assert code == 2 and "--robot" in capsys.readouterr().err
    assert not (tmp_path / "run" / "report.json").exists()


def test_bad_spec_with_robot_is_refused_before_connecting(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trajectory = Path(__file__).resolve().parents[2] / "trajectories" / "example.npz"
    # 192.0.2.1 (TEST-NET-1) is never a robot: a refusal after connecting would take 3 s.
    code = main(["execute", str(trajectory), "--out", str(tmp_path / "run"), "--robot",
                 "192.0.2.1", "--yes", "--ft", "netft:h:99999"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("cutctl: error: --ft netft:h:99999") and "\n" == err[-1]
    assert err.count("\n") == 1
