"""What a benchmark ran on: throughput ratios between models depend on the CPU (its caches, AVX-512, bfloat16 units)."""

from __future__ import annotations

import os
import sys


def _cpuinfo() -> str:
    if not sys.platform.startswith("linux"):
        return ""
    with open("/proc/cpuinfo") as f:
        return f.read()


def bf16_flags() -> list[str] | None:
    """The CPU's bfloat16 features (AMX, AVX-512 BF16) on Linux, which decide whether autocast pays."""
    info = _cpuinfo()
    if not info:
        return None
    return sorted({w for w in info.split() if "bf16" in w or w.startswith("amx")})


def describe_cpu() -> dict[str, object]:
    """The CPU's model name, the cores this process may use, its bfloat16 features and its L3 cache (Linux; else
    what Python knows)."""
    info = _cpuinfo()
    fields = dict(line.split(":", 1) for line in info.splitlines() if ":" in line)
    fields = {k.strip(): v.strip() for k, v in fields.items()}
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    l3 = None
    try:
        with open("/sys/devices/system/cpu/cpu0/cache/index3/size") as f:
            l3 = f.read().strip()
    except OSError:
        pass
    return {"model": fields.get("model name"), "cores": cores, "bf16_flags": bf16_flags(), "l3_cache": l3}
