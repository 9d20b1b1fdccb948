"""OpenBLAS runs on one thread inside a run, and gets its thread count back afterwards."""

from __future__ import annotations

import pytest
from threadpoolctl import ThreadpoolController, threadpool_limits

from emcontact.api import simulate
from emcontact.scenario.load import load_scenario
from emcontact.simulation import Progress
from emcontact.solvers.threads import single_threaded_openblas


def _openblas_threads() -> list[int]:
    pools = ThreadpoolController().select(internal_api="openblas")
    return [int(info["num_threads"]) for info in pools.info()]


@pytest.fixture()
def two_openblas_threads():  # type: ignore[no-untyped-def]
    """OpenBLAS pools set to two threads for the test (the count a 2-core machine starts with)."""
    if not _openblas_threads():  # e.g. a NumPy built against MKL: nothing to limit
        pytest.skip("no OpenBLAS library loaded (the NumPy and SciPy wheels bring one each)")
    with threadpool_limits(limits=2, user_api="blas"):
        yield


def test_context_limits_openblas_and_restores_it(two_openblas_threads: None) -> None:
    before = _openblas_threads()
    assert all(n == 2 for n in before)
    with single_threaded_openblas():
        assert all(n == 1 for n in _openblas_threads())
    assert _openblas_threads() == before


def test_context_restores_after_an_exception(two_openblas_threads: None) -> None:
    before = _openblas_threads()
    with pytest.raises(RuntimeError, match="inside"), single_threaded_openblas():
        raise RuntimeError("inside")
    assert _openblas_threads() == before


def test_run_steps_with_single_threaded_openblas(two_openblas_threads: None) -> None:
    seen: list[list[int]] = []

    def record(p: Progress) -> None:
        seen.append(_openblas_threads())

    scenario = load_scenario("free_flight_2d", ["simulation.end_time=0.03"])
    simulate(scenario, progress=record)
    assert len(seen) == 3
    assert all(n == 1 for threads in seen for n in threads)
    assert all(n == 2 for n in _openblas_threads())
