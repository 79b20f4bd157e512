"""Durable file writes shared by the records: whole lines appended, whole files replaced.

A line is appended with one ``write`` on a descriptor opened for appending and (unless told
otherwise) synced before the call returns, so a process killed at any moment leaves whole lines (at worst one torn last line,
which readers skip); a line the disk has no room for is taken back and raises. A file is
replaced through a temporary file and an atomic rename. Every failed write raises
:class:`OSError` naming the file, so that nothing is reported written that was not.

Both remove the values of the API-key variables in the environment from text
(:func:`apvlm.core.secrets.redact`): the last line of defence behind the VLM layer, which
removes them from replies as they arrive, so that no record, cache entry or page holds a key.
"""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from apvlm.core.errors import ConfigError
from apvlm.core.secrets import key_values, redact

if TYPE_CHECKING:
    import numpy as np

__all__ = ["append_line", "check_writable_folder", "image_bytes", "write_atomic", "write_image"]


def append_line(path: str | Path, line: str, *, sync: bool = True) -> None:
    """Append ``line`` (a newline is added, keys are removed) to ``path`` durably.

    Args:
        path: The file (created, with its folders, if need be).
        line: The line.
        sync: Wait until the line is on the disk (``fsync``, 1 to 10 ms), so that it outlives a
            crash of the system too; without it the line outlives the process once this returns.

    Raises:
        OSError: The line could not be written whole (a full disk: the part written is cut off
            again, so the file keeps whole lines).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    data = (redact(line, key_values()).rstrip("\n") + "\n").encode("utf-8")
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        size = os.fstat(fd).st_size
        try:
            rest = memoryview(data)
            while rest:  # a short write (the disk filling up) goes on until the disk says why it stops
                written = os.write(fd, rest)
                if written == 0:
                    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
                rest = rest[written:]
            if sync:
                os.fsync(fd)
        except OSError as error:
            os.ftruncate(fd, size)
            raise OSError(error.errno, error.strerror, str(path)) from None
    finally:
        os.close(fd)


def write_atomic(path: str | Path, data: str | bytes) -> None:
    """Replace ``path`` with ``data`` (text is written as UTF-8, keys removed) so that readers see
    the old or the new file, never a part.

    The data goes to a temporary file of its own in the same folder (two writers never share one)
    and is renamed over ``path``; on any error the temporary file is removed and ``path`` is as it was.

    Raises:
        OSError: The file could not be written (no room, a read-only disk, ...); its
            ``filename`` is ``path``.
    """
    path = Path(path)
    blob = redact(data, key_values()).encode("utf-8") if isinstance(data, str) else data
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as error:
        raise OSError(error.errno, error.strerror, str(path)) from None
    try:
        os.fchmod(fd, 0o644)  # as append_line makes files, not mkstemp's owner-only mode
        with os.fdopen(fd, "wb") as f:
            f.write(blob)
        os.replace(tmp, path)
    except OSError as error:
        Path(tmp).unlink(missing_ok=True)
        raise OSError(error.errno, error.strerror, str(path)) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def image_bytes(bgr: np.ndarray, suffix: str = ".png") -> bytes:
    """An image (BGR or grey, as OpenCV holds it) encoded as a file of the format ``suffix`` names.

    Raises:
        OSError: The image could not be encoded.
    """
    import cv2

    ok, encoded = cv2.imencode(suffix, bgr)
    if not ok:
        raise OSError(errno.EINVAL, "the image cannot be encoded")
    return encoded.tobytes()


def write_image(path: str | Path, bgr: np.ndarray) -> None:
    """Write an image (BGR or grey, as OpenCV holds it) in the format of ``path``'s suffix
    (:func:`image_bytes`), as :func:`write_atomic` writes: ``cv2.imwrite`` reports a failed write
    only by returning False.

    Raises:
        OSError: The image could not be encoded or written; its ``filename`` is ``path``.
    """
    path = Path(path)
    try:
        data = image_bytes(bgr, path.suffix or ".png")
    except OSError as error:
        raise OSError(error.errno, error.strerror, str(path)) from None
    write_atomic(path, data)


def check_writable_folder(path: str | Path, *, what: str) -> None:
    """Make sure files can be written into the folder ``path``, creating it if need be: checked
    before paid work (VLM calls) whose results would go there.

    Raises:
        ConfigError: One line naming ``what`` (e.g. ``--out``) and the path: it is a file, or the
            folder cannot be created or written into.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ConfigError(f"{what} {path} is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as error:
        raise ConfigError(f"{what} {path} cannot be written to: {error.strerror or error}") from None
