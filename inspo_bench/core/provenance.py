"""Where a result came from: git revision, package versions, machine."""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

PACKAGES = ("inspo-bench", "torch", "numpy", "gym-pusht", "pymunk", "robosuite", "mujoco", "osqp",
            "sqlalchemy")


def git_rev() -> str | None:
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).parent, capture_output=True,
                             text=True, timeout=5)
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return None
    dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=Path(__file__).parent,
                           capture_output=True, text=True, timeout=5).stdout.strip()
    return out.stdout.strip() + ("-dirty" if dirty else "")


def versions() -> dict[str, str]:
    found = {"python": sys.version.split()[0]}
    for name in PACKAGES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return found


def cpu_model() -> str:
    """The processor's kind: rows are exact within one CPU kind, not across kinds (README, "Machines")."""
    try:
        with open("/proc/cpuinfo") as handle:
            described = describe_cpu(handle.read())
    except OSError:
        described = None
    return described or platform.processor() or "unknown"


def describe_cpu(cpuinfo: str) -> str | None:
    """Model name, family/model numbers and widest vector extension of the first processor in a
    /proc/cpuinfo text: virtual machines report a bare "AMD EPYC" for generations whose kernels differ."""
    fields: dict[str, str] = {}
    for line in cpuinfo.split("\n\n", 1)[0].splitlines():
        key, _, value = line.partition(":")
        fields.setdefault(key.strip(), value.strip())
    if "model name" not in fields:
        return None
    flags = set(fields.get("flags", "").split())
    vector = next((name for flag, name in (("amx_tile", "AMX"), ("avx512f", "AVX-512"), ("avx2", "AVX2"))
                   if flag in flags), None)
    details = [f"family {fields['cpu family']} model {fields['model']}"] \
        if "cpu family" in fields and "model" in fields else []
    details += [vector] if vector else []
    return fields["model name"] + (f" [{', '.join(details)}]" if details else "")


def host() -> str:
    return f"{platform.node()} ({cpu_model()}, {platform.machine()}, {os.cpu_count()} cpus, {platform.system()})"


def available_memory() -> int | None:
    """Bytes of memory free for new work (Linux's MemAvailable), or None where it cannot be read."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None
