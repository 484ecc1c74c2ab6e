"""Reading the files a user names (scenes, sweeps, friction tables) with one-line errors.

Whatever the path points to -- nothing, a directory, a FIFO, an unreadable file, a
binary or non-UTF-8 file, an empty file, a file too large to be an input -- the result
is either the file's text or a :class:`~fe_frog.core.parameters.ParameterError` that names
the file and says what is wrong with it. This module imports no DOLFINx.
"""

from __future__ import annotations

import stat
import tomllib
from pathlib import Path
from typing import Any

from fe_frog.core.parameters import ParameterError

__all__ = ["MAX_INPUT_BYTES", "read_text", "read_toml"]

#: The largest input file read [bytes]; a scene is a few kB, a friction table a few 100 kB.
MAX_INPUT_BYTES = 16 * 2**20


def read_text(path: str | Path, what: str, *, missing: str = "") -> str:
    """The UTF-8 text of a user's input file.

    Args:
        path: the file.
        what: what the file is, for the messages (``"scene file"``).
        missing: appended to the message when the file does not exist.

    Returns:
        The text (a UTF-8 byte-order mark is dropped).

    Raises:
        ParameterError: the path does not exist, is not a regular file, cannot be read,
            is larger than :data:`MAX_INPUT_BYTES`, contains NUL bytes (binary), is not
            UTF-8, or holds nothing but white space.
    """
    path = Path(path)
    try:
        st = path.stat()
    except FileNotFoundError:
        raise ParameterError(f"{what} not found: {path}{missing}") from None
    except (OSError, ValueError) as exc:  # permissions on a parent, a name too long, NUL
        raise ParameterError(f"{what} {path} cannot be read: {_reason(exc)}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ParameterError(f"{what} {path} is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise ParameterError(f"{what} {path} is not a regular file")
    if st.st_size > MAX_INPUT_BYTES:
        raise ParameterError(
            f"{what} {path} has {st.st_size} bytes, more than the {MAX_INPUT_BYTES} an "
            "input file may have"
        )
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ParameterError(f"{what} {path} cannot be read: {_reason(exc)}") from None
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise ParameterError(f"{what} {path} is UTF-16 (byte-order mark); save it as UTF-8")
    if b"\x00" in raw:
        raise ParameterError(f"{what} {path} is a binary file (it contains NUL bytes)")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ParameterError(
            f"{what} {path} is not UTF-8 text (byte {raw[exc.start]:#04x} at offset {exc.start})"
        ) from None
    if not text.strip():
        raise ParameterError(f"{what} {path} is empty")
    return text


def read_toml(path: str | Path, what: str, *, missing: str = "") -> dict[str, Any]:
    """A user's TOML file parsed: :func:`read_text`, then :mod:`tomllib`.

    Raises:
        ParameterError: as :func:`read_text`, or the text is not valid TOML (including
            arrays nested too deeply and integers of more digits than Python converts).
    """
    text = read_text(path, what, missing=missing)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{what} {path} is not valid TOML: {exc}") from None
    except (ValueError, RecursionError) as exc:
        msg = "nested too deeply" if isinstance(exc, RecursionError) else str(exc)
        raise ParameterError(f"{what} {path} is not valid TOML: {msg}") from None


def _reason(exc: BaseException) -> str:
    return getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
