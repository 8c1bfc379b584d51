"""Output locations: checked before anything runs, written as one run, never two at once.

Both vehicles' run writers and the command line use this module:

- :func:`check_output_dir` / :func:`check_output_file`: an ``--out`` that is a file, lies below
  a file, is a device or cannot be written, or an ``--html`` that is a folder or cannot be
  written, is a :class:`~tiltquad_drake.core.errors.ConfigError` *before* a simulation starts
  (a finished run is never lost to a bad output path).
- :func:`staged_run_dir`: a run writes into a fresh temporary folder beside its target
  (``.<name>.tmp-<pid>-<random>``) and the folder is swapped in when the run's files are all
  written, so an output folder never mixes the files of two runs; an exception while writing
  leaves the previous folder as it was. Temporary folders left by a killed run are removed by
  the next run into the same target. A lock file (``.<name>.lock``, an ``flock`` released by the
  kernel when its process dies, so a crash leaves no stale lock) refuses a second run into the
  same target while the first one is running.

A target that exists must be empty or hold only a run's outputs (:data:`RUN_FILE_PATTERNS`):
the swap replaces the whole folder, so a folder with anything else in it (``--out .``, a home
folder) is refused instead of being replaced.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import fnmatch
import os
import shutil
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path

from tiltquad_drake.core.errors import ConfigError

#: Files a run folder may hold (what the run writers write); anything else makes a folder
#: foreign, and a run refuses to replace it.
RUN_FILE_PATTERNS = ("log.npz", "timing.npz", "metrics.json", "*.png", "replay.html")
_TMP = ".{name}.tmp-"
_OLD = ".{name}.old-"
_LOCK = ".{name}.lock"


def _nearest_existing(path: Path) -> Path:
    """``path`` or its closest ancestor that exists (the folder a new path is created in)."""
    current = path
    while not os.path.lexists(current):
        if current.parent == current:
            break
        current = current.parent
    return current


def _probe_writable(folder: Path, flag: str, target: Path) -> None:
    """Create and remove a file in ``folder``: the only test that also holds for root, read-only
    file systems and full disks (``os.access`` says yes to root everywhere)."""
    try:
        fd, probe = tempfile.mkstemp(prefix=".tiltquad-probe-", dir=folder)
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ConfigError(
            f"{flag} {str(target)!r} cannot be written: folder {str(folder)!r}: {reason}"
        ) from None
    os.close(fd)
    os.unlink(probe)


def _check_ancestors(path: Path, flag: str) -> Path:
    """The nearest existing ancestor of ``path``, which must be a writable folder."""
    existing = _nearest_existing(path.parent)
    if not existing.is_dir():
        raise ConfigError(
            f"{flag} {str(path)!r} lies below {str(existing)!r}, which is a file, not a folder"
        )
    _probe_writable(existing, flag, path)
    return existing


def check_output_dir(path: str | os.PathLike[str], flag: str = "--out") -> Path:
    """Raise :class:`ConfigError` unless a run can write the folder ``path``; return it.

    ``path`` may not exist yet; if it exists it must be a folder (not a file or a device), and
    the folder it is (or will be) created in must be writable.
    """
    path = Path(path)
    if os.path.lexists(path):
        mode = os.stat(path).st_mode if path.exists() else 0
        if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) or stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode):
            raise ConfigError(f"{flag} {str(path)!r} is a device, not a folder")
        if not path.is_dir():
            raise ConfigError(f"{flag} {str(path)!r} exists and is not a folder")
        _probe_writable(path, flag, path)
    _check_ancestors(path.absolute(), flag)
    return path


def check_output_file(path: str | os.PathLike[str], flag: str = "--html") -> Path:
    """Raise :class:`ConfigError` unless the file ``path`` can be written; return it."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{flag} {str(path)!r} is a folder; give a file name")
    if os.path.lexists(path) and not path.is_file():
        raise ConfigError(f"{flag} {str(path)!r} exists and is not a regular file")
    _check_ancestors(path.absolute(), flag)
    return path


def foreign_files(folder: Path) -> list[str]:
    """Names in ``folder`` that are not a run's outputs (:data:`RUN_FILE_PATTERNS`)."""
    return sorted(
        entry.name
        for entry in folder.iterdir()
        if entry.is_dir() or not any(fnmatch.fnmatchcase(entry.name, p) for p in RUN_FILE_PATTERNS)
    )


@contextlib.contextmanager
def run_lock(target: Path, flag: str = "--out") -> Iterator[Path]:
    """Hold ``.<name>.lock`` beside ``target`` for the run; another holder is a ConfigError."""
    lock_path = target.parent / _LOCK.format(name=target.name)
    while True:
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            if exc.errno not in (errno.EAGAIN, errno.EACCES):
                raise
            try:
                holder = lock_path.read_text().strip() or "?"
            except OSError:
                holder = "?"
            raise ConfigError(
                f"{flag} {str(target)!r} is being written by another run (pid {holder}); "
                "wait for it to finish or choose another folder"
            ) from None
        # The holder before us may have removed the file after we opened it: lock the new one.
        try:
            same = os.fstat(fd).st_ino == os.stat(lock_path).st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield lock_path
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock_path)
        os.close(fd)


def remove_stale(target: Path) -> list[Path]:
    """Remove the temporary folders a killed run left beside ``target`` (call with the lock)."""
    removed = []
    for pattern in (_TMP, _OLD):
        prefix = pattern.format(name=target.name)
        for entry in target.parent.glob(f"{glob_escape(prefix)}*"):
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
    return removed


def glob_escape(text: str) -> str:
    """``text`` with glob metacharacters escaped."""
    return "".join(f"[{c}]" if c in "*?[]" else c for c in text)


@contextlib.contextmanager
def staged_run_dir(target: str | os.PathLike[str], flag: str = "--out") -> Iterator[Path]:
    """Yield a fresh temporary folder beside ``target``; swap it in as ``target`` on success.

    Checks ``target`` (:func:`check_output_dir`), takes its lock, removes stale temporary
    folders, and refuses a ``target`` holding files that are not a run's outputs. On an
    exception (``KeyboardInterrupt`` included) the temporary folder is removed and ``target`` is
    left as it was.
    """
    target = check_output_dir(target, flag)
    if target.exists():
        foreign = foreign_files(target)
        if foreign:
            shown = ", ".join(repr(n) for n in foreign[:3]) + (" …" if len(foreign) > 3 else "")
            raise ConfigError(
                f"{flag} {str(target)!r} holds files that are not a run's outputs ({shown}); "
                "a run replaces its whole folder: choose a new or empty folder"
            )
    target.parent.mkdir(parents=True, exist_ok=True)
    with run_lock(target, flag):
        remove_stale(target)
        stage = Path(
            tempfile.mkdtemp(prefix=_TMP.format(name=target.name) + f"{os.getpid()}-",
                             dir=target.parent)
        )  # fmt: skip
        os.chmod(stage, 0o777 & ~_umask())
        try:
            yield stage
            swap_in(stage, target)
        finally:
            shutil.rmtree(stage, ignore_errors=True)


def swap_in(stage: Path, target: Path) -> None:
    """Replace ``target`` (a folder, or nothing) by ``stage``; the old folder is removed."""
    if not target.exists():
        os.rename(stage, target)
        return
    old = Path(tempfile.mkdtemp(prefix=_OLD.format(name=target.name), dir=target.parent))
    os.rename(target, old / "run")
    os.rename(stage, target)
    shutil.rmtree(old, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
