"""``--ft SPEC``: which force source a robot run reads.

    netft:HOST[:PORT][,cpf=N,cpt=N][,http=PORT]   ATI Net F/T (RDT over UDP, port 49152)
    bota:CONFIG.json                              Bota Systems sensor (bota-driver's JSON)
    franka                                        the robot's estimate O_F_ext_hat_K (coarse)

``cpf``/``cpt`` are the counts per newton and per newton metre; without them the box's
own (``/netftapi2.xml``: ``cfgcpf``, ``cfgcpt``, read over HTTP on ``http``, default 80)
are used. A malformed SPEC is a usage error (exit 2) naming ``--ft``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from cutctl.errors import InputError

KINDS = ("netft", "bota", "franka")
NETFT_RDT_PORT = 49152  # ATI's RDT UDP port
NETFT_HTTP_PORT = 80


@dataclass(frozen=True)
class FtSpec:
    """A parsed ``--ft`` value.

    Attributes:
        kind: "netft", "bota" or "franka".
        text: The SPEC as given (for the report).
        host: Net F/T address.
        port: RDT UDP port.
        http_port: The box's HTTP port (its calibration, when cpf/cpt are not given).
        cpf: Counts per newton (None: the box's).
        cpt: Counts per newton metre (None: the box's).
        config: Bota driver JSON configuration file.
    """

    kind: str
    text: str
    host: str = ""
    port: int = NETFT_RDT_PORT
    http_port: int = NETFT_HTTP_PORT
    cpf: float | None = None
    cpt: float | None = None
    config: Path | None = None

    @property
    def coarse(self) -> bool:
        """The robot's own estimate (offsets of 1-2 N): not a measurement to optimise on."""
        return self.kind == "franka"


def _port(value: str, what: str, spec: str) -> int:
    try:
        port = int(value)
    except ValueError:
        port = -1
    if not 0 < port < 65536:
        raise InputError(f"--ft {spec}: {what} must be a port number 1..65535, got {value!r}")
    return port


def _positive(value: str, what: str, spec: str) -> float:
    try:
        number = float(value)
    except ValueError:
        number = float("nan")
    if not number > 0 or number == float("inf"):
        raise InputError(f"--ft {spec}: {what} must be a positive number of counts, "
                         f"got {value!r}")
    return number


def parse_ft_spec(spec: str) -> FtSpec:
    """Parse ``--ft SPEC`` (see the module docstring).

    Raises:
        InputError: unknown kind, missing host or file, bad port, unknown or bad option.
    """
    kind, _, rest = spec.partition(":")
    if kind == "franka":
        if rest:
            raise InputError(f"--ft {spec}: 'franka' takes no options")
        return FtSpec("franka", spec)
    if kind == "bota":
        if not rest:
            raise InputError(f"--ft {spec}: give the driver's configuration: bota:CONFIG.json")
        path = Path(rest)
        if not path.is_file():
            raise InputError(f"--ft {spec}: {path}: no such file")
        return FtSpec("bota", spec, config=path)
    if kind != "netft":
        raise InputError(f"--ft {spec}: unknown force source {kind!r} (one of "
                         f"{', '.join(KINDS)})")
    address, *options = rest.split(",")
    host, colon, port_text = address.partition(":")
    if not host:
        raise InputError(f"--ft {spec}: give the sensor's address: netft:HOST[:PORT]")
    port = _port(port_text, "PORT", spec) if colon else NETFT_RDT_PORT
    values: dict[str, str] = {}
    for option in options:
        key, sep, value = option.partition("=")
        if not sep or key not in ("cpf", "cpt", "http") or key in values:
            raise InputError(f"--ft {spec}: unknown or repeated option {option!r} "
                             f"(netft takes cpf=N, cpt=N, http=PORT)")
        values[key] = value
    if ("cpf" in values) != ("cpt" in values):
        raise InputError(f"--ft {spec}: give both cpf and cpt, or neither (the box's)")
    return FtSpec("netft", spec, host=host, port=port,
                  http_port=(_port(values["http"], "http", spec) if "http" in values
                             else NETFT_HTTP_PORT),
                  cpf=_positive(values["cpf"], "cpf", spec) if "cpf" in values else None,
                  cpt=_positive(values["cpt"], "cpt", spec) if "cpt" in values else None)
