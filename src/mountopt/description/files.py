"""Reading the files an engine description is made of: UTF-8 text, with or without
Excel's byte-order mark, any line ends."""

from __future__ import annotations

from pathlib import Path

from mountopt.errors import EngineError, MountoptInputError


def not_a_file(path: Path) -> str | None:
    """Why ``path`` cannot be read as a file (``"is a directory, not a file"``, ``"no
    such file"``, ``"not a regular file"``), or None: one wording for every reader."""
    if path.is_dir():
        return "is a directory, not a file"
    if not path.exists():
        return "no such file"
    if not path.is_file():
        return "not a regular file"
    return None


def read_text_file(path: Path, what: str,
                   error: type[MountoptInputError] = EngineError) -> str:
    """The UTF-8 text of a regular file, without a leading byte-order mark (Excel's
    "CSV UTF-8" writes one); an ``error`` naming ``what`` (e.g. ``"engine = 'x.toml'"``)
    if it is missing, a directory, not a regular file, unreadable or not UTF-8 (with
    the byte offset of the first bad byte). Line ends are kept (CRLF too: the
    readers split with ``str.splitlines``, TOML allows both)."""
    problem = not_a_file(path)
    if problem:
        raise error(f"{what}: {problem}")
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise error(f"{what}: cannot be read ({err.strerror or err})") from None
    try:
        return raw.decode("utf-8-sig")  # a leading BOM (EF BB BF) is dropped
    except UnicodeDecodeError as err:
        raise error(f"{what}: not UTF-8 text (byte 0x{raw[err.start]:02x} at byte "
                    f"offset {err.start})") from None
