"""Up-front checks that a requested size fits in the memory available now (a neutral module)."""

from __future__ import annotations

from .exceptions import InputError

__all__ = ["available_memory", "check_fits"]


def available_memory() -> int | None:
    """Bytes of memory available to this process now (``MemAvailable``), else the physical memory."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        import os

        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, OSError, ValueError):  # pragma: no cover - non-POSIX
        return None


def check_fits(need: float, what: str, hint: str = "") -> None:
    """Raise InputError if ``need`` bytes (for ``what``, e.g. "polygon-1000000000 (1e9 robots)")
    exceed the memory available now; the message names the size and the limit."""
    have = available_memory()
    if have is None or need <= have:  # pragma: no branch
        return
    raise InputError(
        f"{what} needs about {need / 1e9:.3g} GB but {have / 1e9:.3g} GB of memory are available"
        + (f": {hint}" if hint else "")
    )
