"""The machine description printed next to every benchmark table."""

from __future__ import annotations

import os
import platform

import numba
import numpy as np
import scipy


def cpu_model() -> str:
    """CPU model name from /proc/cpuinfo (or the platform's processor string)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def mkl_threads() -> str:
    """Threads MKL (PARDISO) uses, or 'n/a' without pypardiso."""
    try:
        from pypardiso.pardiso_wrapper import PyPardisoSolver

        return str(int(PyPardisoSolver().libmkl.mkl_get_max_threads()))
    except Exception:  # informative only
        return "n/a"


def numba_layer() -> str:
    """The threading layer numba uses (known once a parallel function has run)."""
    try:
        return str(numba.threading_layer())  # type: ignore[attr-defined]
    except ValueError:
        return str(getattr(numba.config, "THREADING_LAYER", "default"))


def load_average() -> str:
    """The 1, 5 and 15 minute load averages."""
    return ", ".join(f"{x:.2f}" for x in os.getloadavg())


def machine_lines() -> list[str]:
    """CPU, cores, threads, library versions and the current load average."""
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count() or 0
    return [
        f"CPU: {cpu_model()} ({os.cpu_count()} logical cores, {usable} usable)",
        f"threads: numba {numba.get_num_threads()} ({numba_layer()} layer), MKL {mkl_threads()}",
        f"Python {platform.python_version()}, numpy {np.__version__}, scipy {scipy.__version__}, "
        f"numba {numba.__version__}",
        f"load average (1, 5, 15 min): {load_average()}",
    ]
