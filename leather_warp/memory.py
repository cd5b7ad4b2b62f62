"""How much memory this process may still use: the machine's, its cgroup's, ``RLIMIT_AS``.

Standard library only, so that ``render``'s check before reading maps does not import Warp.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["cgroup_headroom", "available_memory", "address_space_headroom", "bytes_text"]


def bytes_text(n: float) -> str:
    """``n`` bytes for a message: GiB from 1 GiB, MiB below (so a small disk is not "0.0 GiB").

    >>> bytes_text(3 * 2**30), bytes_text(2.5 * 2**20)
    ('3.0 GiB', '2.5 MiB')
    """
    return f"{n / 2**30:.1f} GiB" if n >= 2**30 else f"{n / 2**20:.1f} MiB"


def cgroup_headroom(root: str | Path = "/sys/fs/cgroup") -> int | None:
    """Bytes this process's cgroup may still allocate (its limit minus its use), if it has a limit."""
    root = Path(root)
    pairs = (("memory.max", "memory.current"),  # cgroup v2
             ("memory/memory.limit_in_bytes", "memory/memory.usage_in_bytes"))  # v1
    for limit_name, usage_name in pairs:
        try:
            limit = (root / limit_name).read_text().strip()
            usage = int((root / usage_name).read_text().strip())
        except (OSError, ValueError):
            continue
        if limit.isdigit() and int(limit) < 2**60:  # "max", or v1's huge "unlimited"
            return max(0, int(limit) - usage)
    return None


def available_memory() -> int | None:
    """Memory this process may still use [bytes]: the machine's available memory, or less where
    its cgroup (a container, a CI job) sets a lower limit. ``RLIMIT_AS`` is checked apart
    (:func:`address_space_headroom`), since it counts address space, not memory."""
    have = None
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    have = int(line.split()[1]) * 1024
                    break
    except OSError:
        pass
    if have is None:
        try:
            have = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        except (ValueError, OSError, AttributeError):
            have = None
    room = cgroup_headroom()
    if room is not None:
        have = room if have is None else min(have, room)
    return have


def address_space_headroom() -> int | None:
    """Bytes of address space left under ``RLIMIT_AS`` (``ulimit -v``), if it is set."""
    import resource

    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft == resource.RLIM_INFINITY:
        return None
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            used = next(int(line.split()[1]) * 1024 for line in f if line.startswith("VmSize:"))
    except (OSError, StopIteration, ValueError):
        used = 0
    return max(0, soft - used)
