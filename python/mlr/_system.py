"""What mlr runs on: threads and the CPU kernels in use."""

from __future__ import annotations

from mlr import _core


def cpu_info() -> dict:
    """The kernel levels of this machine and the thread count.

    Returns a dict with "detected" (the fastest level the CPU supports:
    "scalar", "avx2", "avx512" or "amx"), "active" (the level in use),
    "supported" (all levels, slowest first) and "threads".
    """
    return {
        "detected": _core.detected_isa(),
        "active": _core.active_isa(),
        "supported": list(_core.supported_isas()),
        "threads": _core.num_threads(),
    }
