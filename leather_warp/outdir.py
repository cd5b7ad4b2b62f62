"""Output folders that change as one set: staged beside the target, swapped in whole, locked.

A run never writes into its output folder. It takes the folder's lock (a hidden lock file
beside the folder, held with ``flock`` so that the kernel releases it when the process dies, and
removed when the run lets it go),
removes what killed runs left behind, writes every file into a staging folder beside the target
(same file system), carries over the files of the target that the run does not make (a render
the user saved there, say) as hard links, except files of the set's own names (``owned``: a file
the old set had and the new one leaves out goes), and then exchanges the staging folder and the target
in one ``renameat2(RENAME_EXCHANGE)`` call. After a kill at any instant the target is the whole
old set or the whole new set; the old set, now under the staging name, is removed.

Where the exchange is not available (a kernel or file system without ``RENAME_EXCHANGE``), the
target is first renamed aside and the staging folder renamed in; a kill between the two leaves
the old set aside, and the next run into the folder puts it back before doing anything else.

Paths are resolved first (``..``, ``.`` and symbolic links), so one folder named two ways has one
lock. A folder that holds the current working directory cannot be an output folder
(:class:`OutputHoldsCwd`): swapping it would leave the caller's shell in the old, removed one.

Example:
    >>> import pathlib, tempfile
    >>> root = pathlib.Path(tempfile.mkdtemp())
    >>> with output_set(root / "out") as stage:
    ...     _ = (stage / "a.txt").write_text("new")
    >>> (root / "out" / "a.txt").read_text()
    'new'
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import fcntl
import os
import shutil
from pathlib import Path
from typing import Iterable, Iterator

__all__ = ["OutputBusy", "OutputHoldsCwd", "check_target", "output_set", "folder_lock", "exchange"]

OUTPUT_FILES = ("height.exr", "height.png", "normal.png", "cavity.png", "preview.png", "basecolor.png",
                "roughness.png", "ao.png", "orm.png", "params.toml", "material.mtlx", "material.usda", "material.gltf")
"""The files :func:`leather_warp.generate.write_outputs` writes into an output folder
(``material.gltf`` only with ``maps.normal_convention = "opengl"``: glTF has no way to say the
other). Here, not in :mod:`leather_warp.generate`, so that ``render`` reads it without Warp."""

_STAGING = ".{name}.staging-"
_ASIDE = ".{name}.previous-"
_LOCK = ".{name}.lock"


class OutputBusy(RuntimeError):
    """Another run holds the output folder's lock. The message is one line."""


class OutputHoldsCwd(ValueError):
    """The output folder is the current working directory or one above it. The message is one
    line."""


def _hidden(target: Path, pattern: str) -> str:
    return pattern.format(name=target.name)


def _resolved(target: str | Path) -> Path:
    """``target`` as an absolute path without ``.``, ``..`` or symbolic links (so that every name
    of one folder gives one lock and one staging place). ``~`` is the shell's to expand."""
    try:
        return Path(target).resolve()
    except RuntimeError:  # a loop of symbolic links
        raise OSError(errno.ELOOP, "Too many levels of symbolic links", str(target)) from None


_RETRIES = 20
"""How often :func:`folder_lock` locks again when the lock file it locked was replaced meanwhile."""


@contextlib.contextmanager
def folder_lock(target: str | Path, *, optional: bool = False) -> Iterator[Path | None]:
    """Hold the lock of output folder ``target`` (created beside it, never inside) while the block
    runs; raise :class:`OutputBusy` at once if another process holds it.

    ``optional``: for a writer of single files into an existing folder (a render, an export).
    Where no lock file can be made beside the folder (its parent is not writable: ``--out
    ~/render.png`` locks the home folder, whose parent a user cannot write), the block runs
    without the lock and gets None: no ``generate`` can replace such a folder either, since it
    stages its new set in the same place.

    The lock file is removed when the block ends, so no run leaves one behind (a killed run's
    stays until the next run into the folder takes and removes it). Removing it is safe: a run
    that locked the file while it was being removed sees that its path now names another file,
    or none, and takes the lock again.
    """
    target = _resolved(target)
    lock_path = target.parent / _hidden(target, _LOCK)
    fd = None
    for attempt in range(_RETRIES):
        try:
            if not optional:
                target.parent.mkdir(parents=True, exist_ok=True)
            # read-only: flock needs no more, and a lock file another user made (0644) opens too
            fd = os.open(lock_path, os.O_RDONLY | os.O_CREAT | os.O_CLOEXEC, 0o666)
        except OSError as exc:
            if not optional or exc.errno not in (errno.EACCES, errno.EPERM, errno.EROFS) or lock_path.exists():
                raise
            break  # optional, and no lock file can be made there: go on without one
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise OutputBusy(f"{str(target)!r} is being written by another leather-warp run "
                             f"(its lock {lock_path.name} is held): wait for it to finish") from None
        try:
            same = os.stat(lock_path).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same or attempt == _RETRIES - 1:  # the last try keeps its lock (a file system whose inodes disagree)
            break
        os.close(fd)  # the holder before us removed this file after we opened it: lock the new one
        fd = None
    if fd is None:  # optional, and nowhere to put the lock
        yield None
        return
    try:
        yield lock_path
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock_path)  # while still held, so nobody locks a file that is going away
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100
_SYSCALL_RENAMEAT2 = {"x86_64": 316, "aarch64": 276}


def _renameat2(src: Path, dst: Path, flags: int) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    a, b = os.fsencode(src), os.fsencode(dst)
    if hasattr(libc, "renameat2"):
        rc = libc.renameat2(_AT_FDCWD, a, _AT_FDCWD, b, ctypes.c_uint(flags))
    else:
        number = _SYSCALL_RENAMEAT2.get(os.uname().machine)
        if number is None:
            raise OSError(errno.ENOSYS, "renameat2 is not available")
        rc = libc.syscall(number, _AT_FDCWD, a, _AT_FDCWD, b, ctypes.c_uint(flags))
    if rc != 0:
        code = ctypes.get_errno()
        raise OSError(code, os.strerror(code), str(src), None, str(dst))


def exchange(a: str | Path, b: str | Path) -> bool:
    """Swap two paths of one file system atomically (Linux ``renameat2(RENAME_EXCHANGE)``).
    Returns False where the kernel or file system cannot; raises other errors."""
    try:
        _renameat2(Path(a), Path(b), _RENAME_EXCHANGE)
    except OSError as exc:
        if exc.errno in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP, errno.EPERM):
            return False
        raise
    except (AttributeError, TypeError):  # no usable C library
        return False
    return True


def _recover(target: Path) -> None:
    """Put back a set left aside by a fallback swap that was killed, and remove what killed runs
    left behind (the caller holds the lock, so nothing else writes these)."""
    parent = target.parent
    aside = sorted(parent.glob(_hidden(target, _ASIDE) + "*"))
    if aside and not target.exists():
        os.rename(aside.pop(), target)
    for stale in [*aside, *parent.glob(_hidden(target, _STAGING) + "*")]:
        shutil.rmtree(stale, ignore_errors=True)


def _carry_over(target: Path, stage: Path, owned: frozenset[str]) -> None:
    """Hard-link into ``stage`` whatever ``target`` holds that the new set does not make, except
    files named in ``owned`` (the old set's, which the new one replaces or leaves out)."""
    for entry in target.iterdir():
        dest = stage / entry.name
        if dest.exists() or dest.is_symlink() or entry.name.lower() in owned:
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.copytree(entry, dest, symlinks=True, copy_function=_link_or_copy)
        else:
            _link_or_copy(entry, dest)


def _link_or_copy(src, dst) -> None:
    try:
        os.link(src, dst, follow_symlinks=False)
    except OSError:
        shutil.copy2(src, dst, follow_symlinks=False)


def check_target(target: str | Path) -> Path:
    """``target`` resolved, if it can be an output folder: not a file, and not the current working
    directory or a folder above it (:class:`OutputHoldsCwd`)."""
    given = str(target)
    resolved = _resolved(target)
    if resolved.exists() and not resolved.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, "not a folder", str(resolved))
    try:
        cwd = Path.cwd().resolve()
    except FileNotFoundError:  # the shell stands in a removed folder, which no target can hold
        return resolved
    if resolved == cwd or resolved in cwd.parents:
        where = "the current folder" if resolved == cwd else f"a folder above the current one ({cwd})"
        inside = "out" if resolved == cwd else f"{given.rstrip('/')}/out"
        raise OutputHoldsCwd(f"--out = {given!r} is {where}: the output folder is replaced as a whole, which "
                             f"would leave your shell in the old, removed folder; name a folder inside it, "
                             f"e.g. --out {inside}")
    return resolved


@contextlib.contextmanager
def output_set(target: str | Path, owned: Iterable[str] = ()) -> Iterator[Path]:
    """Yield an empty staging folder; when the block succeeds, it becomes ``target`` in one step.

    Files of ``target`` that the new set does not make are kept (hard links into the staging
    folder), except those named in ``owned`` (any case): files of the old set that the new one
    leaves out (the material's, after ``maps.material = false``) go, so the folder never mixes
    two sets. ``leather_warp.generate`` passes :data:`OUTPUT_FILES`; by default nothing is owned.

    ``target`` is created if needed (its parents too) and must be a folder if it exists. If the
    block raises (or the process is interrupted), the staging folder is removed and ``target``
    is left exactly as it was. Two processes cannot write one target at once
    (:class:`OutputBusy`).
    """
    target = check_target(target)
    with folder_lock(target):
        _recover(target)
        stage = target.parent / f"{_hidden(target, _STAGING)}{os.getpid()}"
        stage.mkdir()
        try:
            yield stage
            if target.exists():
                _carry_over(target, stage, frozenset(n.lower() for n in owned))
                if exchange(stage, target):
                    shutil.rmtree(stage)  # the old set, now under the staging name
                else:
                    aside = target.parent / f"{_hidden(target, _ASIDE)}{os.getpid()}"
                    os.rename(target, aside)
                    os.rename(stage, target)
                    shutil.rmtree(aside)
            else:
                os.rename(stage, target)
        except BaseException:
            shutil.rmtree(stage, ignore_errors=True)
            raise
