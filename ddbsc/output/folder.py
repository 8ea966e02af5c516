"""Output folders: held by one run at a time, named safely, cleaned of ddbsc's files only.

- :class:`FolderLock` holds a folder for one process (an ``fcntl`` lock through
  ``filelock``, released by the kernel even when the process is killed) and records who
  holds it, so that a second run into the same folder is refused with one line naming the
  holder.
- :func:`safe_component` turns any name (a scene name, a sweep label) into one path
  component that stays inside the folder it is joined to.
- :func:`is_temporary` tells the temporary files of :func:`ddbsc.output.export.atomic_write`
  for the files ddbsc writes from anything else a user keeps in the folder.
"""

from __future__ import annotations

import datetime
import json
import os
import re
import socket
import sys
from pathlib import Path

from ..errors import DDBSCError
from .layout import HOLDER, LOCK, is_temporary

#: Longest name :func:`safe_component` returns (file systems allow 255 bytes).
MAX_NAME = 100


class FolderInUseError(DDBSCError):
    """An output folder that another ddbsc process holds (see :class:`FolderLock`)."""


def safe_component(name: object, fallback: str = "run") -> str:
    """``name`` as one path component that cannot leave the folder it is joined to.

    Letters, digits and ``_ . , = + - ~`` are kept; every other character (``/``, ``\\``,
    NUL, control characters, spaces) becomes ``_``; leading dots become ``_`` (no ``..``,
    no hidden files); the result has at most :data:`MAX_NAME` characters, and an empty
    one is ``fallback``.

    >>> safe_component("../../etc/x"), safe_component("hair"), safe_component("a\\0b")
    ('___.._etc_x', 'hair', 'a_b')
    """
    text = re.sub(r"[^\w.,=+~-]", "_", str(name), flags=re.UNICODE)
    text = re.sub(r"^\.+", lambda m: "_" * len(m.group()), text)[:MAX_NAME]
    return text or fallback


def is_safe_component(name: object) -> bool:
    """True if ``name`` is a string that :func:`safe_component` leaves as it is."""
    return isinstance(name, str) and bool(name) and safe_component(name) == name


def _holder(folder: Path) -> str:
    """Who holds ``folder``, from its holder file, in words."""
    try:
        info = json.loads((folder / HOLDER).read_text(encoding="utf-8"))
        who = f"process {int(info['pid'])} on {info['host']}"
        command = " ".join(str(a) for a in info.get("argv", []))[:200]
        since = str(info.get("since", ""))[:19]
    except (OSError, ValueError, KeyError, TypeError):
        return "another ddbsc process"
    return f"{who} (`{command}`, since {since})" if command else who


class FolderLock:
    """Hold ``folder`` for this process while a run writes it; a context manager.

    Parameters
    ----------
    folder : path-like
        An existing folder.

    Raises
    ------
    FolderInUseError
        From :meth:`acquire` (``with``), if another process holds the folder; the message
        names it (pid, host, command line, start time).
    OSError
        If the lock file cannot be created (a read-only folder).
    """

    def __init__(self, folder: str | os.PathLike):
        from filelock import FileLock

        self.folder = Path(folder)
        self._lock = FileLock(self.folder / LOCK, timeout=0)
        self.held = False

    def acquire(self) -> FolderLock:
        from filelock import Timeout

        try:
            self._lock.acquire()
        except Timeout:
            raise FolderInUseError(
                f"{self.folder}: in use by {_holder(self.folder)}; wait until it ends, or "
                "give another output folder"
            ) from None
        self.held = True
        from .export import write_json

        try:
            write_json(
                self.folder / HOLDER,
                {
                    "pid": os.getpid(),
                    "host": socket.gethostname(),
                    "argv": ["ddbsc", *sys.argv[1:]] if sys.argv else [],
                    "since": datetime.datetime.now().isoformat(timespec="seconds"),
                },
            )
        except BaseException:
            self.release()
            raise
        return self

    def release(self) -> None:
        if not self.held:
            return
        self.held = False
        try:
            (self.folder / HOLDER).unlink(missing_ok=True)
        finally:
            self._lock.release()

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


__all__ = [
    "HOLDER",
    "LOCK",
    "FolderInUseError",
    "FolderLock",
    "is_safe_component",
    "is_temporary",
    "safe_component",
]
