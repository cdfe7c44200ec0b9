"""A PNG encoder for the execution figures and the keyframe strip: 8-bit RGB, no row
filter, one zlib stream.

A PNG (ISO/IEC 15948) is the 8-byte signature and chunks, each
``length (4 B, big-endian) | type (4 B) | data | CRC-32 of type and data``:

* ``IHDR``: width, height (4 B each), bit depth 8, colour type 2 (RGB), compression 0,
  filter method 0, interlace 0;
* ``IDAT``: the zlib stream of the scanlines, each row preceded by its filter type
  byte, here always 0 (None): the row's bytes as they are;
* ``IEND``: empty.

Why not Pillow's encoder: for RGB it tries the five row filters on every row and keeps
the one with the smallest sum of absolute values, which costs more than the
compression itself. On the five figures of the example (990 x 630 and 900 x 540-630 px)
at zlib level 1: 122 ms with Pillow, 34 ms here, for files of the same size (±3 %: a
line plot is mostly runs of one colour, which deflate codes as well unfiltered); the
keyframe strip (2400 x 360 px of rendered scene) at level 2: 29.5 ms and 190 KB with
Pillow, 9.7 ms and 164 KB here. Every reader decodes the pixels exactly
(tests/io/test_png.py, against Pillow's decoder). ``zlib.compress`` releases the GIL,
so a figure is compressed on a thread while the next one is drawn
(:class:`cutctl.report.plots.FigureWriter`; matplotlib's Agg buffer, encoded here:
:func:`cutctl.plotting.save_figure`). Base layer: numpy, the standard library and
:mod:`cutctl.files` (:func:`save_png`).
"""

from __future__ import annotations

import os
import struct
import zlib

import numpy as np
from numpy.typing import NDArray

from cutctl.files import atomic_path

SIGNATURE = b"\x89PNG\r\n\x1a\n"
FILTER_NONE = 0  # the scanline's filter type byte


def _chunk(kind: bytes, data: bytes) -> bytes:
    """length | type | data | CRC-32(type + data), big-endian."""
    return (struct.pack(">I", len(data)) + kind + data
            + struct.pack(">I", zlib.crc32(data, zlib.crc32(kind))))


def encode_png(pixels: NDArray[np.uint8], level: int = 1) -> bytes:
    """The PNG file of an (H, W, 3) uint8 RGB image.

    Args:
        pixels: (H, W, 3) rows top to bottom, H, W >= 1.
        level: zlib compression level, 0 (stored) ... 9.

    Raises:
        ValueError: not an (H, W, 3) uint8 array of at least one pixel, or a bad level.
    """
    if pixels.dtype != np.uint8 or pixels.ndim != 3 or pixels.shape[2] != 3:
        raise ValueError(f"expected (H, W, 3) uint8 pixels, got {pixels.dtype} {pixels.shape}")
    height, width = pixels.shape[:2]
    if height < 1 or width < 1:
        raise ValueError(f"an image of {width} x {height} px has no pixels")
    if not 0 <= level <= 9:
        raise ValueError(f"zlib level must be 0 ... 9, got {level}")
    scanlines = np.empty((height, 1 + 3 * width), dtype=np.uint8)
    scanlines[:, 0] = FILTER_NONE
    scanlines[:, 1:] = pixels.reshape(height, 3 * width)
    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    return (SIGNATURE + _chunk(b"IHDR", header)
            + _chunk(b"IDAT", zlib.compress(scanlines.tobytes(), level))
            + _chunk(b"IEND", b""))


def save_png(path: str | os.PathLike[str], pixels: NDArray[np.uint8], level: int = 1) -> None:
    """Write :func:`encode_png` of ``pixels`` at ``path`` atomically (encoded first, then
    a temporary name renamed: a reader never sees half a file, a bad image writes
    nothing)."""
    data = encode_png(pixels, level)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
