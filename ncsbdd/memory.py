"""Memory available for a model, and the guard that refuses work that would not fit."""

from __future__ import annotations

import os

from .errors import ModelTooLargeError

__all__ = ["available_bytes", "guard", "peak_memory_mb"]


def available_bytes() -> int:
    """Memory the process can still take: `MemAvailable` on Linux, else physical memory."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def guard(estimate: int, what: str, knobs: str, fraction: float = 0.8) -> None:
    """Raise `ModelTooLargeError` when `estimate` bytes exceed `fraction` of what is free."""
    free = available_bytes()
    if estimate > fraction * free:
        raise ModelTooLargeError(
            f"{what} needs about {estimate / 2**30:.3g} GiB, but only {free / 2**30:.3g} GiB is "
            f"available: {knobs}")


def peak_memory_mb() -> float:
    """Peak resident memory of this process so far, in MiB (`getrusage`; kB on Linux)."""
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
