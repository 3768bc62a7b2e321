"""File helpers shared by every writer: JSON sources and atomic writes."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ._errors import InputError


def read_json_source(source: str | os.PathLike | Mapping[str, Any], kind: str
                     ) -> tuple[Any, str]:
    """A JSON document from a file path, JSON text or an already parsed mapping.

    Returns the document and how error messages name it (the path, or ``kind``).  Raises
    ``InputError`` naming the file for an unreadable file or invalid JSON.
    """
    if isinstance(source, Mapping):
        return source, kind
    where = kind
    text = str(source)
    if isinstance(source, os.PathLike) or not text.lstrip().startswith("{"):
        where = text
        try:
            text = Path(source).read_text()
        except OSError as exc:
            raise InputError(f"cannot read {kind} file {where}: {exc}") from exc
    try:
        return json.loads(text), where
    except json.JSONDecodeError as exc:
        raise InputError(f"{where}: not valid JSON ({exc})") from exc


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    write_bytes_atomic(path, text.encode())


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename.

    Raises ``InputError`` naming the path when the folder does not exist or is not writable;
    nothing is left behind on failure.
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise InputError(f"cannot write {path}: folder {folder} does not exist")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror or exc}") from exc
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        # mkstemp creates 0600; give the file the mode an ordinary open() would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
