"""Write the reference arrays that tests compare today's code against (``tests/data``).

A test that checks "the model is unchanged" compares with arrays stored here, within a
tolerance the test justifies, never with a digest of floats: the last bits of a float
result depend on the machine (SIMD paths, libm, BLAS), not on the model. Each reference
is one function of today's code; this script stores its arrays, thinned to every
``stride``-th sample to keep the files small, with the stride in the file.

Regenerate only for an intended change of a model, and say so in the commit::

    python -m tests.data.make_references                 # every reference
    python -m tests.data.make_references ideal_excision  # one

References:

* ``ideal_excision.npz``: :func:`tests.tissue.helpers.ideal_excision_wrench` (the ideal
  phantom's force [N] and torque [N·m] on the nominal excision with 3 Hz sawing, 1 kHz,
  10 801 samples), every 5th sample (5 ms: the wrench changes on the >= 20 ms scale of
  the sawing and the crack state is cumulative, so a change at any tick shows in the
  stored ones).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

import numpy as np

from cutctl.files import atomic_path

DATA_DIR = Path(__file__).resolve().parent


def _ideal_excision() -> dict[str, np.ndarray]:
    from cutctl.sim.tissue.config import load_tissue_config
    from tests.tissue.helpers import ideal_excision_wrench

    return ideal_excision_wrench(load_tissue_config())


# name -> (function of today's code giving the full arrays, stride of the stored samples)
REFERENCES: dict[str, tuple[Callable[[], dict[str, np.ndarray]], int]] = {
    "ideal_excision": (_ideal_excision, 5),
}


def reference_path(name: str) -> Path:
    """Where the reference ``name`` is stored."""
    return DATA_DIR / f"{name}.npz"


def thinned(arrays: dict[str, np.ndarray], stride: int) -> dict[str, np.ndarray]:
    """Every ``stride``-th sample (axis 0) of each array, the first one included."""
    return {key: np.ascontiguousarray(value[::stride]) for key, value in arrays.items()}


def load_reference(name: str) -> tuple[dict[str, np.ndarray], int]:
    """(stored arrays, their stride) of the reference ``name``."""
    with np.load(reference_path(name), allow_pickle=False) as stored:
        arrays = {key: stored[key] for key in stored.files if key != "stride"}
        return arrays, int(stored["stride"])


def write_reference(name: str) -> Path:
    """Compute the reference ``name`` with today's code and store it (atomically)."""
    compute, stride = REFERENCES[name]
    arrays = thinned(compute(), stride)
    path = reference_path(name)
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, stride=np.int64(stride), **arrays)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.data.make_references",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", metavar="NAME",
                        help=f"references to write (default: all of {', '.join(REFERENCES)})")
    args = parser.parse_args(argv)
    unknown = [name for name in args.names if name not in REFERENCES]
    if unknown:
        parser.error(f"no reference {unknown[0]!r} (known: {', '.join(REFERENCES)})")
    for name in args.names or list(REFERENCES):
        path = write_reference(name)
        print(f"{path}: {path.stat().st_size} bytes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
