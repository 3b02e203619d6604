"""Atomic file writes: write to a temp file beside the target, rename on success, remove on failure.

- Temp names are short (`.dextag-<host>-<pid>-<random><suffix>`), so a target name of up to 255 bytes works.
- The output gets the mode a plain `open()` would give (0666 minus the umask), not mkstemp's 0600.
- An interrupt (Ctrl-C, SIGTERM) at any moment of the write leaves the old file: a signal that arrives while
  the temp file is written is remembered (C code such as h5py's may swallow the KeyboardInterrupt it raises)
  and re-raised instead of renaming; during the rename itself the signals are blocked, so the rename either
  happens whole or not at all.
- Temp files of our naming left by a killed process (its pid gone on this host) are swept on the next write
  into the same folder.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import signal
import socket
import threading
import zlib
from pathlib import Path
from typing import Iterator

TMP_PREFIX = ".dextag-"
HOST_TAG = f"{zlib.crc32(socket.gethostname().encode()) & 0xFFFF:04x}"
_TMP_NAME = re.compile(r"^\.dextag-([0-9a-f]{4})-(\d+)-[0-9a-f]{8}(\.[A-Za-z0-9]{1,8})?$")
_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def sweep_stale_temps(folder: str | os.PathLike) -> list[Path]:
    """Remove temp files of our naming in `folder` whose writer (same host, that pid) is gone; returns them."""
    removed = []
    try:
        entries = list(os.scandir(folder))
    except OSError:
        return removed
    for entry in entries:
        m = _TMP_NAME.match(entry.name)
        if not m or m.group(1) != HOST_TAG or int(m.group(2)) == os.getpid() or _pid_alive(int(m.group(2))):
            continue
        with contextlib.suppress(OSError):
            if entry.is_file(follow_symlinks=False):
                os.unlink(entry.path)
                removed.append(Path(entry.path))
    return removed


def temp_name(suffix: str = ".tmp") -> str:
    suffix = suffix if re.fullmatch(r"\.[A-Za-z0-9]{1,8}", suffix or "") else ".tmp"
    return f"{TMP_PREFIX}{HOST_TAG}-{os.getpid()}-{secrets.token_hex(4)}{suffix}"


class _SignalWatch:
    """Remembers SIGINT/SIGTERM during a write (main thread only) and raises KeyboardInterrupt as usual."""

    def __init__(self):
        self.caught: int | None = None
        self.previous: dict[int, object] = {}
        self.active = threading.current_thread() is threading.main_thread()

    def __enter__(self):
        if self.active:
            for sig in _SIGNALS:
                if signal.getsignal(sig) is not signal.SIG_IGN:  # a process told to ignore it still does
                    self.previous[sig] = signal.signal(sig, self._handler)
        return self

    def _handler(self, signum, frame):
        self.caught = signum
        raise KeyboardInterrupt

    def __exit__(self, *exc):
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)
        return False


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temp path in the target's folder; on clean exit it replaces `path`, on error it is removed.

    Nothing half-written is ever visible under `path`, and an interrupt never leaves a replaced file behind
    a failed write (module docstring).
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sweep_stale_temps(path.parent)
    tmp_path = path.parent / temp_name(suffix or path.suffix or ".tmp")
    fd = os.open(tmp_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666 & ~_umask())
    os.close(fd)
    try:
        with _SignalWatch() as watch:
            yield tmp_path
            if watch.caught is not None:  # swallowed somewhere inside the write: never rename a suspect file
                raise KeyboardInterrupt
            blocked = watch.active and hasattr(signal, "pthread_sigmask")
            if blocked:
                signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
            try:
                os.chmod(tmp_path, 0o666 & ~_umask())  # writers that recreate the file (h5py "w") reset it
                os.replace(tmp_path, path)
            finally:
                if blocked:
                    signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)  # a pending signal is delivered now
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_text_atomic(path: str | os.PathLike, text: str) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(text)
