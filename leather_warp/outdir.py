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
lock. Some folders cannot be output folders (:class:`OutputRefused`): one that holds the current
working directory (swapping it would leave the caller's shell in the old, removed one), the home
folder, a mount point (it cannot be renamed) and a folder with a mount point inside (its files
would be copied into the new set and removed from the mounted file system with the old one).
The staging folder gets the target's mode, owner and extended attributes (ACLs) before anything
is written into it, so a shared folder's set-group-ID bit, group and ACLs stay.

Readers of a set (``render``, the studio) hold :func:`reading_set` while they read: a shared lock
on the folder itself, which the swap waits for, so a reader sees the old set or the new one,
never some of each.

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
import re
import shutil
import sys
import time
from pathlib import Path
from typing import Iterable, Iterator

__all__ = ["OutputBusy", "OutputRefused", "OutputHoldsCwd", "check_not_busy", "check_target", "output_set", "folder_lock",
           "reading_set", "exchange"]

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


class OutputRefused(ValueError):
    """The folder cannot be an output folder (see the module text). The message is one line."""


class OutputHoldsCwd(OutputRefused):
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
            try:  # read-write: NFSv4 takes an exclusive lock only on a descriptor open for writing
                fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o666)
            except PermissionError:  # a lock file another user made (0644): flock needs no more than reading
                fd = os.open(lock_path, os.O_RDONLY | os.O_CREAT | os.O_CLOEXEC, 0o666)
        except OSError as exc:
            if not optional or exc.errno not in (errno.EACCES, errno.EPERM, errno.EROFS) or lock_path.exists():
                raise
            break  # optional, and no lock file can be made there: go on without one
        for wait in (0.02, 0.05, None):  # a look by check_not_busy holds it for an instant: not busy
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if wait is None:
                    os.close(fd)
                    raise _busy(target, lock_path) from None
                time.sleep(wait)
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


def _busy(target: Path, lock_path: Path) -> OutputBusy:
    return OutputBusy(f"{str(target)!r} is being written by another leather-warp run "
                      f"(its lock {lock_path.name} is held): wait for it to finish")


def check_not_busy(target: str | Path) -> None:
    """Raise :class:`OutputBusy` if another process holds the lock of output folder ``target``
    now; creates nothing. A quick look before a run's slow start (its imports): the run itself
    still takes the lock (:func:`folder_lock`)."""
    target = _resolved(target)
    lock_path = target.parent / _hidden(target, _LOCK)
    try:
        fd = os.open(lock_path, os.O_RDONLY | os.O_CLOEXEC)
    except OSError:
        return
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)  # shared: two looks at once do not see each other
    except BlockingIOError:
        raise _busy(target, lock_path) from None
    except OSError:
        pass
    finally:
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
        _remove_tree(stale)


def _carry_over(target: Path, stage: Path, owned: frozenset[str]) -> None:
    """Hard-link into ``stage`` whatever ``target`` holds that the new set does not make, except
    files named in ``owned`` (the old set's, which the new one replaces or leaves out)."""
    for entry in target.iterdir():
        dest = stage / entry.name
        if dest.exists() or dest.is_symlink() or entry.name.lower() in owned or _ATOMIC_TEMP.match(entry.name):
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
    """``target`` resolved, if it can be an output folder: not a file, and none of the folders
    :class:`OutputRefused` names (see the module text)."""
    given = str(target)
    try:
        resolved = _resolved(target)
    except OSError as exc:  # a loop of symbolic links
        raise OutputRefused(f"--out = {given!r} cannot be resolved: {exc.strerror}") from None
    if resolved.exists() and not resolved.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, "not a folder", str(resolved))
    try:
        cwd = Path.cwd().resolve()
    except FileNotFoundError:  # the shell stands in a removed folder, which no target can hold
        cwd = None
    if cwd is not None and (resolved == cwd or resolved in cwd.parents):
        where = "the current folder" if resolved == cwd else f"a folder above the current one ({cwd})"
        inside = "out" if resolved == cwd else f"{given.rstrip('/')}/out"
        raise OutputHoldsCwd(f"--out = {given!r} is {where}: the output folder is replaced as a whole, which "
                             f"would leave your shell in the old, removed folder; name a folder inside it, "
                             f"e.g. --out {inside}")
    try:
        home = Path.home().resolve()
    except (RuntimeError, KeyError, OSError):  # no home folder to compare with
        home = None
    if home is not None and (resolved == home or resolved in home.parents):
        what = "your home folder" if resolved == home else f"a folder above your home folder ({home})"
        raise OutputRefused(f"--out = {given!r} is {what}: the output folder is replaced as a whole; name a "
                            f"folder inside it, e.g. --out {given.rstrip('/')}/leather")
    if resolved.is_dir():
        if _is_mount(resolved):
            raise OutputRefused(f"--out = {given!r} is a mount point, which cannot be replaced (the new set is "
                                f"renamed into place): name a folder inside it, e.g. --out {given.rstrip('/')}/leather")
        mount = _mount_inside(resolved)
        if mount is not None:
            raise OutputRefused(f"--out = {given!r} holds a mount point ({mount.relative_to(resolved)}): the "
                                "output folder is replaced as a whole, and a mounted file system cannot move "
                                "with it; unmount it or name another folder")
    return resolved


def _mount_points() -> list[Path] | None:
    """Every mount point of this process's mount namespace (``/proc/self/mountinfo``: bind
    mounts of a folder of the same disk too, which ``st_dev`` does not tell apart), or None
    where that file is missing (not Linux)."""
    try:
        with open("/proc/self/mountinfo", encoding="utf-8", errors="surrogateescape") as f:
            lines = f.read().splitlines()
    except OSError:
        return None
    unescape = lambda m: chr(int(m.group(1), 8))  # noqa: E731 - "\040" for a space, and so on
    fields = [line.split() for line in lines]
    return [Path(re.sub(r"\\([0-7]{3})", unescape, f[4])) for f in fields if len(f) > 4]


def _is_mount(folder: Path) -> bool:
    points = _mount_points()
    return folder in points if points is not None else os.path.ismount(folder)


def _mount_inside(folder: Path) -> Path | None:
    """The first mount point below ``folder`` (another file system, or a bind mount), or None."""
    points = _mount_points()
    if points is not None:
        inside = sorted(p for p in points if folder in p.parents)
        return inside[0] if inside else None
    device = os.stat(folder).st_dev
    for root, dirs, _ in os.walk(folder, followlinks=False):
        for name in dirs:
            path = Path(root, name)
            with contextlib.suppress(OSError):
                if os.lstat(path).st_dev != device:
                    return path
    return None


def _copy_folder_attributes(src: Path, dst: Path) -> int:
    """Give ``dst`` the owner, group and extended attributes (ACLs among them) of ``src``, and its
    mode (with the set-group-ID bit) plus the owner's rwx, as far as this process may (an owner it
    may not give is kept). Returns ``src``'s mode, for the swap to set exactly."""
    st = os.stat(src)
    with contextlib.suppress(OSError):
        os.chown(dst, st.st_uid, st.st_gid)
    with contextlib.suppress(OSError):
        os.chown(dst, -1, st.st_gid)  # a group of ours, where the owner could not be given
    with contextlib.suppress(OSError):  # writable for the run until the swap, which sets the mode exactly
        os.chmod(dst, (st.st_mode & 0o7777) | 0o700)
    if hasattr(os, "listxattr"):
        with contextlib.suppress(OSError):
            for name in os.listxattr(src):
                with contextlib.suppress(OSError):
                    os.setxattr(dst, name, os.getxattr(src, name))
    return st.st_mode & 0o7777


def _remove_tree(path: Path) -> None:
    """``shutil.rmtree`` that never goes into a mounted file system (a mount appearing in the old
    set meanwhile keeps its files; its mount point stays)."""
    points = _mount_points()
    mounts = {m for m in points or () if path in m.parents}
    device = os.lstat(path).st_dev

    def mounted(p: str) -> bool:
        if Path(p) in mounts:
            return True
        with contextlib.suppress(OSError):
            return os.lstat(p).st_dev != device
        return False

    if not mounts and (points is not None or _mount_inside(path) is None):  # no table: look by st_dev
        shutil.rmtree(path, ignore_errors=True)
        return
    for root, dirs, files in os.walk(path, topdown=True):
        dirs[:] = [d for d in dirs if not mounted(os.path.join(root, d))]  # not into a mount
        for name in files:
            with contextlib.suppress(OSError):
                os.unlink(os.path.join(root, name))
    for root, dirs, _ in os.walk(path, topdown=False):
        for name in dirs:
            p = os.path.join(root, name)
            with contextlib.suppress(OSError):
                os.unlink(p) if os.path.islink(p) else os.rmdir(p)  # a mount point stays: busy
    with contextlib.suppress(OSError):
        os.rmdir(path)


@contextlib.contextmanager
def reading_set(folder: str | Path) -> Iterator[None]:
    """Hold a shared lock on output folder ``folder`` while the block reads it: a ``generate``
    into it waits with its swap until the block ends, so the block reads one set. Many readers
    may hold it at once. Where the folder cannot be opened or locked, the block runs without."""
    folder = Path(folder)
    for _ in range(_RETRIES):
        try:
            fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
        except OSError:
            yield
            return
        try:
            fcntl.flock(fd, fcntl.LOCK_SH)
            if os.stat(folder).st_ino == os.fstat(fd).st_ino:  # not swapped out while we waited
                break
        except OSError:
            pass
        os.close(fd)
        fd = None
    try:
        yield
    finally:
        if fd is not None:
            os.close(fd)


def _swap_lock(target: Path) -> int | None:
    """An exclusive lock on the folder ``target`` itself, taken once every :func:`reading_set`
    reader has let go (saying so if that is not at once); None where it cannot be opened or
    locked (the swap then goes on, as it did before readers locked)."""
    try:
        fd = os.open(target, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    except OSError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            print(f"leather-warp: waiting for a reader of {str(target)!r} (a render) to finish before the new set "
                  "replaces it", file=sys.stderr)
            fcntl.flock(fd, fcntl.LOCK_EX)
    except OSError:  # no locks on this file system (ENOLCK, EINVAL)
        os.close(fd)
        return None
    except BaseException:  # Ctrl-C while waiting
        os.close(fd)
        raise
    return fd


_ATOMIC_TEMP = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp(\.[A-Za-z0-9]+)?$")
"""The temporary name of a file being written by :func:`leather_warp.io.atomic_path` (``.<name>.<8
random characters>.tmp<suffix>``): one that a killed render or export left behind."""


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
        aside = target.parent / f"{_hidden(target, _ASIDE)}{os.getpid()}"
        stage.mkdir()
        mode = None
        try:
            if target.is_dir():
                mode = _copy_folder_attributes(target, stage)  # before any file: a set-group-ID folder's group goes to them
            yield stage
            if target.exists():
                readers = _swap_lock(target)  # first: nothing saved into the folder from here on is lost
                try:
                    mount = _mount_inside(target)  # mounted since the check: refused, nothing changed
                    if mount is not None:
                        raise OutputRefused(f"--out = {str(target)!r} holds a mount point "
                                            f"({mount.relative_to(target)}): unmount it or name another folder")
                    _carry_over(target, stage, frozenset(n.lower() for n in owned))
                    if mode is not None:
                        with contextlib.suppress(OSError):
                            os.chmod(stage, mode)
                    swapped = exchange(stage, target)
                    if not swapped:
                        os.rename(target, aside)
                        os.rename(stage, target)
                finally:
                    if readers is not None:
                        os.close(readers)
                _remove_tree(stage if swapped else aside)  # the old set
            else:
                os.rename(stage, target)
        except BaseException:
            if aside.exists() and not target.exists():  # the fallback swap failed between its renames
                os.rename(aside, target)
            if stage.exists():
                _remove_tree(stage)
            raise
