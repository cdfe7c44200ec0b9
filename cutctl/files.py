"""Safe file input/output: no pickle on load, atomic writes (temporary name + rename),
TOML and JSON read with one-line errors naming the file.

The typed accessors of a parsed TOML document (:func:`toml_number`,
:func:`toml_numbers`) are the one place where every configuration reader (scene,
scalpel, tissue, realism, force model, dynamics) turns TOML values into numbers: a
number is an ``int`` or ``float`` (never a ``bool``, which Python counts as an int,
nor a string, which numpy would parse) and finite; a list of numbers has exactly the
shape asked for at every depth. Anything else is None for the reader to refuse with
its own one-line :class:`~cutctl.errors.ConfigError` naming the key: no wrong type
reaches numpy's conversions (which raise ``ValueError`` on ``"x"``, or accept ``"1"``
and ``true``).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import tempfile
import tomllib
import zipfile
import zlib
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from cutctl.errors import ConfigError, InputError


def load_npz(path: str | os.PathLike[str], what: str = "file") -> dict[str, np.ndarray]:
    """Load every array of an ``.npz`` file without ever unpickling.

    Args:
        path: File to read.
        what: Noun used in error messages (e.g. ``"trajectory"``).

    Returns:
        Mapping key -> array (fully read into memory).

    Raises:
        InputError: The file is missing, not an npz archive, or holds object arrays.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{what} {p}: no such file")
    if not zipfile.is_zipfile(p):
        raise InputError(f"{what} {p}: not a readable .npz archive")
    try:
        with np.load(p, allow_pickle=False) as archive:
            return {key: np.asarray(archive[key]) for key in archive.files}
    except ValueError as exc:
        # numpy raises ValueError for object arrays when allow_pickle=False.
        raise InputError(f"{what} {p}: refused (object/pickled arrays are not allowed)") from exc
    except (OSError, zipfile.BadZipFile, EOFError, KeyError, zlib.error) as exc:
        raise InputError(f"{what} {p}: not a readable .npz archive ({exc})") from exc


@contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it onto ``path`` on success.

    On any exception the temporary file is removed and ``path`` is untouched, so
    readers never see a half-written output.
    """
    final = Path(path)
    final.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{final.name}.", suffix=".tmp" + final.suffix,
                                    dir=final.parent)
    tmp = Path(tmp_name)
    try:  # from here on (a signal's exception included) the temporary file is removed
        os.close(fd)
        os.chmod(tmp, 0o666 & ~_current_umask())  # mkstemp makes 0600: outputs are ordinary
        yield tmp
        os.replace(tmp, final)
    finally:
        if tmp.exists():
            tmp.unlink()


def remove_temporaries(directory: str | os.PathLike[str], names: Iterable[str]) -> list[Path]:
    """Remove what :func:`atomic_path` left of ``names`` in ``directory`` (the temporaries
    ``.NAME.XXXXXXXX.tmp.SUFFIX`` of a writer killed before it could remove them, e.g. a
    stuck worker); returns the paths removed. The final files are not touched."""
    folder = Path(directory)
    removed = []
    for name in names:
        final = Path(name)
        for stray in folder.glob(f".{final.name}.*.tmp{final.suffix}"):
            stray.unlink(missing_ok=True)
            removed.append(stray)
    return removed


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def save_npz_atomic(path: str | os.PathLike[str], arrays: Mapping[str, Any]) -> None:
    """Write arrays to ``path`` (uncompressed npz) atomically."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        payload: dict[str, Any] = {k: np.asarray(v) for k, v in arrays.items()}
        np.savez(fh, **payload)


def save_json_atomic(path: str | os.PathLike[str], obj: Any) -> None:
    """Write ``obj`` as indented JSON to ``path`` atomically (numpy scalars allowed)."""
    text = json.dumps(obj, indent=2, default=_json_default, allow_nan=False)
    save_text_atomic(path, text + "\n")


def save_text_atomic(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def require_writable_dir(directory: str | os.PathLike[str], flag: str) -> None:
    """Create ``directory`` if needed and check a file can be made in it, before any work.

    Raises:
        InputError: It cannot be created or written (names ``flag`` and the directory).
    """
    path = Path(directory)
    try:
        path.mkdir(parents=True, exist_ok=True)
        probe = path / ".cutctl-write-test"
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise InputError(f"{flag}: cannot write there ({exc.strerror})") from exc


def load_json(path: str | os.PathLike[str], what: str = "file") -> Any:
    """Read a JSON file, raising :class:`InputError` with the path on failure."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{what} {p}: no such file")
    try:
        return json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{what} {p}: not valid JSON ({exc})") from exc


def load_toml(path: str | os.PathLike[str], what: str = "config") -> dict[str, Any]:
    """Parse a TOML file, raising :class:`ConfigError` with one line naming the file.

    Args:
        path: File to read.
        what: Noun the message starts with (e.g. ``"config"``, ``"tissue config"``).

    Returns:
        The document's top-level table.

    Raises:
        ConfigError: ``"{what} {path}: ..."``: no such file, cannot be read (a folder, no
            permission), not UTF-8 text, or not valid TOML (tomllib's line and column).
    """
    p = Path(path)
    try:
        with open(p, "rb") as stream:
            return tomllib.load(stream)
    except FileNotFoundError:
        raise ConfigError(f"{what} {p}: no such file") from None
    except OSError as exc:
        raise ConfigError(f"{what} {p}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{what} {p}: not UTF-8 text (not a TOML file)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{what} {p}: not valid TOML ({exc})") from None


def toml_number(value: Any, integer: bool = False) -> float | int | None:
    """``value`` if it is a finite TOML number (an integer with ``integer``), else None.

    Args:
        value: A value of a parsed TOML document.
        integer: Only an integer will do (returned as ``int``).

    Returns:
        ``float(value)`` (``int`` with ``integer``), or None: a bool, a string, a list, a
        table, a date, NaN or an infinity.
    """
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    if integer:
        return value if isinstance(value, int) else None
    return float(value) if math.isfinite(value) else None


def toml_numbers(value: Any, shape: tuple[int, ...]) -> np.ndarray | None:
    """``value`` as a float64 array of ``shape`` if it is nested lists of exactly that
    shape whose every leaf is a finite number (:func:`toml_number`), else None.

    Args:
        value: A value of a parsed TOML document.
        shape: The lengths at each depth, e.g. ``(3,)`` or ``(7, 6)``.
    """
    flat: list[float] = []

    def collect(node: Any, depth: int) -> bool:
        if depth == len(shape):
            number = toml_number(node)
            if number is None:
                return False
            flat.append(float(number))
            return True
        if not isinstance(node, list) or len(node) != shape[depth]:
            return False
        return all(collect(item, depth + 1) for item in node)

    if not collect(value, 0):
        return None
    return np.array(flat, dtype=np.float64).reshape(shape)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


_CHUNK = 1 << 20  # [bytes] read per hash update


def file_sha256(path: str | os.PathLike[str], what: str = "file") -> str:
    """Hex SHA-256 of a file's bytes.

    Raises:
        InputError: The file cannot be read (naming ``what`` and the path).
    """
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as handle:
            while chunk := handle.read(_CHUNK):
                digest.update(chunk)
    except OSError as exc:
        raise InputError(f"{what} {path}: cannot be read ({exc.strerror or exc})") from exc
    return digest.hexdigest()


def json_sha256(document: Any) -> str:
    """Hex SHA-256 of a JSON document in canonical form (sorted keys, no spaces)."""
    text = json.dumps(document, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
