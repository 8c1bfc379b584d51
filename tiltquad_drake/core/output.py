"""Output locations: checked before anything runs, never a user's files, written as one run.

Every command that writes uses this module (``simulate``, ``compare``, ``compare-illumination``,
``campaign``, ``replay --html``):

- :func:`check_output_dir` / :func:`check_output_file`: an ``--out`` that is a file, lies below
  a file, is a device or cannot be written, or an ``--html`` that is a folder or cannot be
  written, is a :class:`~tiltquad_drake.core.errors.ConfigError` *before* a simulation starts
  (a finished run is never lost to a bad output path). So is an output that is one of the
  command's inputs, or (``--html``) an existing file that tiltquad did not write, unless
  ``force``.
- :class:`Layout`: what a command writes into its folder. A folder that exists must be empty or
  be that command's own (:meth:`Layout.refusal`); anything else is refused, never overwritten.
- :func:`claim_folder`: the checks, then a lock file (``.<name>.lock``, an ``flock`` released by
  the kernel when its process dies, so a crash leaves no stale lock) that refuses a second
  command into the same folder while the first one is running; temporary folders left by a
  killed run are removed. A campaign writes into its claimed folder as it goes (it resumes).
- :func:`output_folder` (:func:`staged_run_dir` yields just its stage): a run writes into a
  fresh temporary folder beside its target (``.<name>.tmp-<pid>-<random>``) that is swapped in
  when the run's files are written, so an output folder never mixes the files of two runs; an
  exception before the essentials are written leaves the previous folder as it was. The
  essentials (log, metrics: :meth:`OutputFolder.essentials`) come first; once they are written
  an interruption or an exception keeps them (the folder is swapped in with what is there), and
  an extra that cannot be written (a figure, ``replay.html``: :meth:`OutputFolder.extra`) is
  named in :attr:`OutputFolder.unwritten` instead of costing the run.

A target that is a symbolic link is followed: the folder it points to is written (and locked),
the link stays. A target that cannot be renamed (a mount point) is filled in place: its old
outputs are removed and the new ones moved in, each file still written atomically.
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import fcntl
import fnmatch
import json
import os
import secrets
import shutil
import stat
import tempfile
import threading
from collections.abc import Callable, Iterable, Iterator, Sequence
from pathlib import Path
from typing import TypeVar

from tiltquad_drake.core.errors import ConfigError, OutputError
from tiltquad_drake.core.interrupts import (
    Interrupted,
    deferred_interrupts,
    noticed_interrupts,
    signal_of,
)

#: Files a run folder may hold (what the run writers write); anything else makes a folder
#: foreign, and a run refuses to replace it.
RUN_FILE_PATTERNS = ("log.npz", "timing.npz", "metrics.json", "*.png", "replay.html")
#: Names this module and the atomic writers leave while writing (a lock, temporary folders and
#: files): part of any command's folder.
TRANSIENT_PATTERNS = (".*.lock", ".*.tmp-*", ".*.old-*", ".*.tmp")
#: errno values of a rename that cannot move a folder (a mount point, another file system, a
#: parent that refuses it), where the folder is filled in place instead.
CANNOT_RENAME = (errno.EBUSY, errno.EXDEV, errno.EPERM, errno.EACCES)
#: errno values of a full disk or quota: the remaining extras are not attempted.
DISK_FULL = (errno.ENOSPC, errno.EDQUOT)
_TMP = ".{name}.tmp-"
_OLD = ".{name}.old-"
_LOCK = ".{name}.lock"
T = TypeVar("T")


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


def _real(path: Path) -> Path:
    """``path`` with every symbolic link resolved (a link as the last part too)."""
    return Path(os.path.realpath(path))


def _in_place(real: Path) -> bool:
    """Whether the folder ``real`` is a mount point: it cannot be renamed, so it is written in
    place, with its stage and lock inside it."""
    return real.is_dir() and os.path.ismount(real)


def _inside(path: Path, folder: Path) -> bool:
    return path == folder or folder in path.parents


def _check_inputs(
    path: Path, flag: str, inputs: Iterable[str | os.PathLike[str]], *, folder: bool
) -> None:
    real = _real(path)
    for given in inputs:
        source = _real(Path(given))
        both = os.path.exists(source) and os.path.exists(real)
        same = source == real or (both and os.path.samefile(source, real))  # a hard link too
        if same or (folder and _inside(source, real)):
            where = "is" if same else "holds"
            named = "" if os.fspath(given) == os.fspath(path) else f" {str(given)!r},"
            raise ConfigError(
                f"{flag} {str(path)!r} {where}{named} an input of this command; "
                f"choose another {'folder' if folder else 'file'}"
            )


def check_output_dir(
    path: str | os.PathLike[str],
    flag: str = "--out",
    inputs: Iterable[str | os.PathLike[str]] = (),
) -> Path:
    """Raise :class:`ConfigError` unless a command can write the folder ``path``; return it.

    ``path`` may not exist yet; if it exists it must be a folder (not a file or a device; a
    symbolic link to a folder is followed), and the folder it is (or will be) created in must be
    writable. None of ``inputs`` (the command's input files) may be ``path`` or lie in it.
    """
    path = Path(path)
    if os.path.lexists(path):
        mode = os.stat(path).st_mode if path.exists() else 0
        if stat.S_ISCHR(mode) or stat.S_ISBLK(mode) or stat.S_ISFIFO(mode) or stat.S_ISSOCK(mode):
            raise ConfigError(f"{flag} {str(path)!r} is a device, not a folder")
        if path.is_symlink() and not path.exists():
            raise ConfigError(f"{flag} {str(path)!r} is a symbolic link to nothing")
        if not path.is_dir():
            raise ConfigError(f"{flag} {str(path)!r} exists and is not a folder")
        _probe_writable(path, flag, path)
    _check_inputs(path, flag, inputs, folder=True)
    if not _in_place(_real(path)):
        _check_ancestors(_real(path.absolute()), flag)
    return path


def check_output_file(
    path: str | os.PathLike[str],
    flag: str = "--html",
    *,
    inputs: Iterable[str | os.PathLike[str]] = (),
    signature: bytes | None = None,
    force: bool = False,
) -> Path:
    """Raise :class:`ConfigError` unless the file ``path`` can be written; return it.

    Never one of ``inputs`` (the command's input files, ``force`` or not). An existing file is
    replaced only if tiltquad wrote it (its first 4 kB hold ``signature``), or with ``force``.
    """
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{flag} {str(path)!r} is a folder; give a file name")
    if os.path.lexists(path) and not path.is_file():
        raise ConfigError(f"{flag} {str(path)!r} exists and is not a regular file")
    _check_inputs(path, flag, inputs, folder=False)
    if path.is_file() and not force and not _signed(path, signature):
        raise ConfigError(
            f"{flag} {str(path)!r} exists and was not written by tiltquad; give a new file "
            "name, or add --force to replace it"
        )
    _check_ancestors(_real(path.absolute()), flag)
    return path


def _signed(path: Path, signature: bytes | None) -> bool:
    """Whether the first 4 kB of the file ``path`` hold ``signature`` (False for None)."""
    if signature is None:
        return False
    try:
        with path.open("rb") as handle:
            return signature in handle.read(4096)
    except OSError:
        return False


def _matches(name: str, patterns: Iterable[str]) -> bool:
    return any(fnmatch.fnmatchcase(name, p) for p in patterns)


def transient(name: str) -> bool:
    """Whether ``name`` is one this module or the atomic writers leave while writing."""
    return _matches(name, TRANSIENT_PATTERNS)


@dataclasses.dataclass(frozen=True)
class Layout:
    """What a command writes into its output folder: how its own folder is told from a user's.

    ``files`` and ``folders``: glob patterns of its files and of its subfolders (each with its
    own layout, or None for anything); ``signatures``: file name -> bytes its first 4 kB hold
    when the command wrote it; ``owner``: for a folder that is not empty, None if it is this
    command's, else why not (replaces the name checks). ``what`` and ``rule`` word the refusal.
    """

    what: str
    rule: str
    files: tuple[str, ...] = ()
    folders: tuple[tuple[str, Layout | None], ...] = ()
    signatures: tuple[tuple[str, bytes], ...] = ()
    owner: Callable[[Path], str | None] | None = None

    def foreign(self, folder: Path, prefix: str = "") -> list[str]:
        """Entries of ``folder`` (and, by their layouts, of its subfolders) this command does
        not write, as paths relative to ``folder``."""
        names = []
        for entry in sorted(folder.iterdir()):
            name = entry.name
            if _matches(name, TRANSIENT_PATTERNS):
                continue
            if entry.is_dir() and not entry.is_symlink():
                sub = [lay for pattern, lay in self.folders if fnmatch.fnmatchcase(name, pattern)]
                if not sub:
                    names.append(prefix + name)
                elif sub[0] is not None:
                    names += sub[0].foreign(entry, f"{prefix}{name}/")
            elif not entry.is_file() or not _matches(name, self.files):
                names.append(prefix + name)
            elif name in dict(self.signatures) and not _signed(entry, dict(self.signatures)[name]):
                names.append(prefix + name)
        return names

    def refusal(self, folder: Path, flag: str, shown: Path) -> str | None:
        """Why this command may not write the existing ``folder`` (None: it may)."""
        if not any(not _matches(e.name, TRANSIENT_PATTERNS) for e in folder.iterdir()):
            return None  # empty
        if self.owner is not None:
            reason = self.owner(folder)
            return None if reason is None else f"{flag} {str(shown)!r} {reason}"
        foreign = self.foreign(folder)
        if not foreign:
            return None
        listed = ", ".join(repr(n) for n in foreign[:3]) + (" …" if len(foreign) > 3 else "")
        return (
            f"{flag} {str(shown)!r} holds files that are not {self.what} ({listed}); "
            f"{self.rule}: choose a new or empty folder"
        )


#: A ``simulate`` run's folder: the run writers' files only.
RUN_LAYOUT = Layout("a run's outputs", "a run replaces its whole folder", RUN_FILE_PATTERNS)


def foreign_files(folder: Path, layout: Layout = RUN_LAYOUT) -> list[str]:
    """Names in ``folder`` that are not ``layout``'s (default: a run's outputs)."""
    return layout.foreign(Path(folder))


def _lock_path(real: Path) -> Path:
    name = _LOCK.format(name=real.name)
    return real / name if _in_place(real) else real.parent / name


_held: dict[str, int] = {}  # lock files this process holds -> nesting depth
_held_guard = threading.Lock()


@contextlib.contextmanager
def run_lock(target: Path, flag: str = "--out", shown: Path | None = None) -> Iterator[Path]:
    """Hold ``.<name>.lock`` beside ``target`` (inside a mount point) while the block runs;
    another process holding it is a ConfigError naming ``shown`` (default ``target``). The same
    process may take it again (a command that claims a folder, then calls the function that
    writes it, which claims it too)."""
    lock_path = _lock_path(_real(target))
    key = os.fspath(lock_path)
    with _held_guard:
        if key in _held:
            _held[key] += 1
            nested = True
        else:
            nested = False
    if nested:
        try:
            yield lock_path
        finally:
            with _held_guard:
                _held[key] -= 1
        return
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
                f"{flag} {str(shown or target)!r} is being written by another run (pid {holder}); "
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
    with _held_guard:
        _held[key] = 1
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield lock_path
    finally:
        with _held_guard:
            del _held[key]
        with contextlib.suppress(OSError):
            os.unlink(lock_path)
        os.close(fd)


def remove_stale(target: Path) -> list[Path]:
    """Remove the temporary folders a killed run left beside ``target`` (and inside it, for a
    mount point); call with the lock."""
    removed = []
    places = [target.parent] + ([target] if _in_place(target) else [])
    for pattern in (_TMP, _OLD):
        prefix = pattern.format(name=target.name)
        for place in places:
            for entry in place.glob(f"{glob_escape(prefix)}*"):
                shutil.rmtree(entry, ignore_errors=True)
                removed.append(entry)
    return removed


def glob_escape(text: str) -> str:
    """``text`` with glob metacharacters escaped."""
    return "".join(f"[{c}]" if c in "*?[]" else c for c in text)


@contextlib.contextmanager
def claim_folder(
    target: str | os.PathLike[str],
    layout: Layout = RUN_LAYOUT,
    flag: str = "--out",
    inputs: Iterable[str | os.PathLike[str]] = (),
) -> Iterator[Path]:
    """Check ``target`` (:func:`check_output_dir`, then ``layout``'s refusal), lock it, remove
    stale temporaries; yield the real folder (symbolic links resolved). The folder itself is
    created by whoever writes it."""
    shown = Path(target)
    check_output_dir(shown, flag, inputs)
    real = _real(shown.absolute())

    def refuse() -> None:
        reason = layout.refusal(real, flag, shown) if real.is_dir() else None
        if reason:
            raise ConfigError(reason)

    refuse()
    real.parent.mkdir(parents=True, exist_ok=True)
    with run_lock(real, flag, shown):
        remove_stale(real)
        refuse()  # again under the lock: another command may have written it meanwhile
        yield real


class OutputFolder:
    """A folder being written by one run (or comparison): its stage, and what is kept.

    ``stage`` is the temporary folder the files go to. :meth:`essentials` writes what must not
    be lost; after it, an interruption or error keeps the stage (``kept``). :meth:`extra` writes
    an optional output; one that fails is listed in ``unwritten`` as (what, reason). ``note``
    is the kept part, as an interruption's line says it; ``describe`` (if set) words it from
    the written folder instead.
    """

    def __init__(self, target: Path, real: Path, stage: Path) -> None:
        self.target = target
        self.real = real
        self.stage = stage
        self.kept = False
        self.swapped = False
        self.unwritten: list[tuple[str, str]] = []
        self.note = f"the log and metrics are in {target}"
        self.writing: str | None = None
        self.describe: Callable[[Path], str] | None = None
        self._disk_full: str | None = None

    @contextlib.contextmanager
    def essentials(self, what: str = "the log and metrics") -> Iterator[None]:
        """Write ``what`` in the block: a signal is held until it is written (a second one
        stops at once); a write error is an :class:`OutputError` saying what was kept (nothing,
        unless something was kept before)."""
        with deferred_interrupts():
            try:
                yield
            except OSError as exc:
                if not self.kept:
                    kept = f"{self.target} was left as it was"
                else:  # a comparison's runs: swapped in all the same
                    kept = self.describe(self.stage) if self.describe else self.note
                raise OutputError(
                    f"could not write {what} into {self.target}: {_reason(exc)}; {kept}"
                ) from exc
            self.kept = True

    def extra(self, what: str, write: Callable[[], T]) -> T | None:
        """``write()`` an optional output ``what`` and return its value; on an ``OSError``
        (a full disk) return None and list it in :attr:`unwritten`. After a full disk the
        remaining extras are not attempted."""
        if self._disk_full is not None:
            self.unwritten.append((what, self._disk_full))
            return None
        self.writing = what  # left set by an interruption: its line names what it stopped
        try:
            with noticed_interrupts():  # a signal swallowed inside the drawing still stops
                value = write()
        except OSError as exc:
            reason = _reason(exc)
            self.unwritten.append((what, reason))
            if exc.errno in DISK_FULL:
                self._disk_full = reason
            value = None
        self.writing = None
        return value


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc) or type(exc).__name__


def runs_kept(folder: Path, shown: Path, missing: str) -> str:
    """What an interrupted comparison kept in ``folder``: "the runs a, b (partial) are in DIR;
    ``missing``" (a run is partial when its metrics say it was interrupted)."""
    names = []
    for entry in sorted(folder.iterdir()):
        metrics = entry / "metrics.json"
        if entry.is_dir() and not transient(entry.name) and metrics.is_file():
            try:
                partial = bool(json.loads(metrics.read_text()).get("interrupted"))
            except (OSError, ValueError, AttributeError):
                partial = True
            names.append(entry.name + (" (partial)" if partial else ""))
    if not names:
        return f"no run finished; {missing}"
    runs = f"the run {names[0]} is" if len(names) == 1 else f"the runs {', '.join(names)} are"
    return f"{runs} in {shown}; {missing}"


def describe_unwritten(unwritten: Sequence[tuple[str, str]]) -> str:
    """``[("the figures", r), ("replay.html", r)]`` as "the figures and replay.html (r)"."""
    reasons = {reason for _, reason in unwritten}
    if len(reasons) == 1:
        names = [what for what, _ in unwritten]
        joined = ", ".join(names[:-1]) + " and " + names[-1] if len(names) > 1 else names[0]
        return f"{joined} ({reasons.pop()})"
    return ", ".join(f"{what} ({reason})" for what, reason in unwritten)


_open_folders = threading.local()


def _stack() -> list[OutputFolder]:
    if not hasattr(_open_folders, "stack"):
        _open_folders.stack = []
    return _open_folders.stack


@contextlib.contextmanager
def output_folder(
    target: str | os.PathLike[str],
    layout: Layout = RUN_LAYOUT,
    flag: str = "--out",
    inputs: Iterable[str | os.PathLike[str]] = (),
) -> Iterator[OutputFolder]:
    """Claim ``target`` (:func:`claim_folder`) and yield an :class:`OutputFolder` whose stage
    replaces it at the end.

    An exception (``KeyboardInterrupt`` included) before :meth:`OutputFolder.essentials` is
    done removes the stage and leaves ``target`` as it was. After it, the stage is swapped in
    with what it holds and the exception goes on; an interruption becomes an
    :class:`~tiltquad_drake.core.interrupts.Interrupted` whose note says where the kept files
    are. A folder written into another one's stage (a comparison's runs) makes that one kept.
    """
    shown = Path(target)
    with claim_folder(shown, layout, flag, inputs) as real:
        place = real if _in_place(real) else real.parent
        stage = Path(tempfile.mkdtemp(prefix=_TMP.format(name=real.name) + f"{os.getpid()}-",
                                      dir=place))  # fmt: skip
        os.chmod(stage, 0o777 & ~_umask())
        output = OutputFolder(shown, real, stage)
        _stack().append(output)
        try:
            try:
                yield output
            except BaseException as exc:
                if not output.kept:
                    raise
                stop = exc
                try:
                    _commit(output)
                except KeyboardInterrupt as late:  # held during the swap, raised after it
                    stop = late
                if isinstance(stop, KeyboardInterrupt):
                    raise Interrupted(signal_of(stop), _kept_note(output)) from None
                raise
            try:
                _commit(output)
            except KeyboardInterrupt as late:  # held during the swap: the outputs are in place
                raise Interrupted(signal_of(late), _kept_note(output)) from None
        finally:
            _stack().remove(output)
            if output.swapped:
                for outer in _stack():
                    if _inside(real, outer.stage):
                        outer.kept = True
            if output.swapped or not output.kept:
                shutil.rmtree(stage, ignore_errors=True)


def _kept_note(output: OutputFolder) -> str:
    """What an interruption of ``output`` kept, as its line says it."""
    note = output.describe(output.real) if output.describe else output.note
    if output.writing is not None:
        note += f"; stopped while writing {output.writing}"
    return note


def _commit(output: OutputFolder) -> None:
    """Swap the stage in, signals held (the two renames are never cut apart); a failure keeps
    the stage and says where it is."""
    with deferred_interrupts():
        try:
            swap_in(output.stage, output.real)
        except OSError as exc:
            raise OutputError(
                f"could not move the finished outputs into {output.target}: {_reason(exc)}; "
                f"they are in {output.stage}"
            ) from exc
        output.swapped = True


@contextlib.contextmanager
def staged_run_dir(target: str | os.PathLike[str], flag: str = "--out") -> Iterator[Path]:
    """:func:`output_folder` for a run's folder, yielding only its stage (a folder whose files
    all count: the stage is swapped in only if the block ends without an exception)."""
    with output_folder(target, RUN_LAYOUT, flag) as output:
        yield output.stage


def swap_in(stage: Path, target: Path) -> None:
    """Replace ``target`` (a folder, or nothing) by ``stage``; the old folder is removed.

    A ``target`` that cannot be renamed (:data:`CANNOT_RENAME`: a mount point) is filled in
    place (:func:`fill_in_place`). A failure between the two renames puts the old folder back.
    """
    if not os.path.lexists(target):
        os.rename(stage, target)
        return
    if stage.parent == target:
        fill_in_place(stage, target)
        return
    old = target.parent / f"{_OLD.format(name=target.name)}{os.getpid()}-{secrets.token_hex(4)}"
    try:
        os.rename(target, old)
    except OSError as exc:
        if exc.errno not in CANNOT_RENAME:
            raise
        fill_in_place(stage, target)
        return
    try:
        os.rename(stage, target)
    except BaseException:
        os.rename(old, target)
        raise
    shutil.rmtree(old, ignore_errors=True)


def fill_in_place(stage: Path, target: Path) -> None:
    """Replace the contents of ``target`` by those of ``stage`` (which may lie inside it): the
    old entries go first (the caller checked they are the command's own), then each new one is
    moved in (renamed, or copied to a temporary name and renamed across file systems)."""
    for entry in list(target.iterdir()):
        if entry == stage or _matches(entry.name, TRANSIENT_PATTERNS):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()
    for entry in list(stage.iterdir()):
        _move_into(entry, target / entry.name)
    shutil.rmtree(stage, ignore_errors=True)


def _move_into(source: Path, destination: Path) -> None:
    try:
        os.rename(source, destination)
        return
    except OSError as exc:
        if exc.errno != errno.EXDEV:
            raise
    temporary = destination.with_name(f".{destination.name}.tmp-{secrets.token_hex(4)}")
    if source.is_dir():
        shutil.copytree(source, temporary)
    else:
        shutil.copy2(source, temporary)
    os.rename(temporary, destination)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
