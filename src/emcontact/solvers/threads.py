"""The BLAS thread pools during a run: OpenBLAS on one thread, MKL and numba untouched.

NumPy and SciPy each load an OpenBLAS with one worker thread per core. emcontact's only
OpenBLAS calls are vector reductions (norms, dot products) and small dense products, but on
vectors of more than a few thousand entries OpenBLAS hands them to its pool, and its workers keep
spinning after every call. They then compete for the cores with the threads that do the work: the
numba threads of the element assembly and MKL's threads inside PARDISO. Measured on the two-tori
model (37 440 unknowns, 2 cores, ``benchmarks/tori_newton_breakdown.py``): one Newton step of
three iterations took 907 ms with the default pools and 437 ms with OpenBLAS on one thread; a
norm of a 37 440-vector took 2.7 ms instead of 20 us, a PARDISO refactorisation about 180 ms
instead of 100 ms. The same limit on MKL's own threads (``KMP_BLOCKTIME=0``) changed nothing
measurable, so MKL keeps its pool.

:func:`single_threaded_openblas` sets the limit for a block of code and restores the previous
thread counts afterwards; :func:`emcontact.simulation.run` runs its time loop inside it. Code
that calls :class:`emcontact.integrators.stepper.Stepper` directly can do the same.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

from threadpoolctl import ThreadpoolController


@contextlib.contextmanager
def single_threaded_openblas() -> Iterator[None]:
    """While active, every OpenBLAS library loaded in the process uses one thread.

    Libraries are looked up when the block is entered (NumPy's and SciPy's OpenBLAS are loaded
    by then, since emcontact imports both). Other thread pools (MKL, OpenMP, numba) are left as
    they are. The previous thread counts are restored on exit, also after an exception.
    """
    pools = ThreadpoolController().select(internal_api="openblas")
    with pools.limit(limits=1):
        yield


__all__ = ["single_threaded_openblas"]
