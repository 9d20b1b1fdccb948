"""The bordered solve against a direct solve of the wanted saddle-point system."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest
import scipy.sparse as sp

from emcontact.errors import SolverError
from emcontact.solvers.bordered import BorderedSystem


def _kkt(A: np.ndarray, B: np.ndarray, C: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """[A B_ids; C_ids 0] for the rows ``ids`` (columns of B, rows of C)."""
    m = ids.size
    return np.block([[A, B[:, ids]], [C[ids], np.zeros((m, m))]])


def _problem(seed: int, n: int = 30, rows: int = 8) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A = A @ A.T + n * np.eye(n)  # mass-dominated, as the Newton matrices
    A[0, 1] += 0.3  # not symmetric
    C = rng.standard_normal((rows, n))
    B = -1.7 * C.T + 0.01 * rng.standard_normal((n, rows))  # force columns near -C^T
    return A, B, C


def _counted_held_solve(
    seed: int, held: list[int]
) -> tuple[tuple[np.ndarray, ...], np.ndarray, Callable[[np.ndarray], np.ndarray], list[int]]:
    """A problem, its held rows, a solve with their saddle-point matrix and the list of the
    right-hand-side counts of its calls."""
    A, B, C = _problem(seed)
    H = np.array(held, dtype=np.int64)
    K_held = _kkt(A, B, C, H)
    calls: list[int] = []

    def solve(b: np.ndarray) -> np.ndarray:
        calls.append(1 if b.ndim == 1 else b.shape[1])
        return np.linalg.solve(K_held, b)

    return (A, B, C), H, solve, calls


@pytest.mark.parametrize(
    ("held", "wanted"),
    [
        ([1, 3, 4], [1, 3, 4]),  # same set: one plain solve
        ([1, 3, 4], [0, 1, 3, 4, 6]),  # rows added
        ([1, 3, 4, 7], [3, 7]),  # rows dropped
        ([1, 3, 4, 7], [0, 3, 5, 7]),  # both
        ([2, 5], []),  # all dropped
        ([], [2, 6]),  # none held
    ],
)
def test_bordered_solution_is_the_wanted_systems(held: list[int], wanted: list[int]) -> None:
    A, B, C = _problem(len(held) * 10 + len(wanted))
    n = A.shape[0]
    H, N = np.array(held, dtype=np.int64), np.array(wanted, dtype=np.int64)
    K_held = _kkt(A, B, C, H)
    K_want = _kkt(A, B, C, N)
    E = N[~np.isin(N, H)]
    system = BorderedSystem(
        lambda b: np.linalg.solve(K_held, b), n, H, N,
        sp.csr_matrix(B[:, E]), sp.csr_matrix(C[E]),
    )  # fmt: skip
    assert system.border == E.size + int((~np.isin(H, N)).sum())
    rhs = np.random.default_rng(5).standard_normal(n + N.size)
    x = system.solve(rhs)
    x_ref = np.linalg.solve(K_want, rhs)
    err = np.linalg.norm(x - x_ref) / np.linalg.norm(x_ref)
    print(f"held {held} -> {wanted}: relative error {err:.1e} (tolerance 1e-12)")
    assert err <= 1e-12


def test_dependent_added_row_is_reported() -> None:
    A, B, C = _problem(3)
    n = A.shape[0]
    C[5] = 2.0 * C[1]  # the added row 5 repeats the held row 1
    B[:, 5] = 2.0 * B[:, 1]
    H, N = np.array([1, 2]), np.array([1, 2, 5])
    K_held = _kkt(A, B, C, H)
    with pytest.raises(SolverError, match="singular"):
        BorderedSystem(
            lambda b: np.linalg.solve(K_held, b), n, H, N,
            sp.csr_matrix(B[:, [5]]), sp.csr_matrix(C[[5]]),
        )  # fmt: skip


def test_bad_sizes_are_refused() -> None:
    n = 30
    with pytest.raises(ValueError, match="increasing"):
        BorderedSystem(lambda b: b, n, np.array([3, 1]), np.array([1]), sp.csr_matrix((n, 0)),
                       sp.csr_matrix((0, n)))  # fmt: skip
    with pytest.raises(ValueError, match="do not fit"):
        BorderedSystem(lambda b: b, n, np.array([1]), np.array([1, 2]), sp.csr_matrix((n, 0)),
                       sp.csr_matrix((0, n)))  # fmt: skip


def test_known_columns_are_not_solved_again() -> None:
    """A border that gets the columns of an earlier one solves only for the new ones, and the
    result is the same wanted system's solution."""
    (A, B, C), H, solve, calls = _counted_held_solve(11, [1, 3, 4, 7])
    n = A.shape[0]

    first_rows = np.array([0, 3, 4, 5, 7], dtype=np.int64)  # adds 0 and 5, drops 1
    first = BorderedSystem(solve, n, H, first_rows, sp.csr_matrix(B[:, [0, 5]]),
                           sp.csr_matrix(C[[0, 5]]))  # fmt: skip
    assert first.solved_columns == 3
    # the next set adds 0, 5 and 6 and drops 1 and 4: columns of 0, 5 and of dropping 1 known
    N = np.array([0, 3, 5, 6, 7], dtype=np.int64)
    known = [first.column(0), first.column(1), None, first.column(2), None]
    calls.clear()
    system = BorderedSystem(solve, n, H, N, sp.csr_matrix(B[:, [0, 5, 6]]),
                            sp.csr_matrix(C[[0, 5, 6]]), known)  # fmt: skip
    assert system.solved_columns == 2 and calls == [2]
    rhs = np.random.default_rng(2).standard_normal(n + N.size)
    x_ref = np.linalg.solve(_kkt(A, B, C, N), rhs)
    err = np.linalg.norm(system.solve(rhs) - x_ref) / np.linalg.norm(x_ref)
    print(f"border with 3 of 5 columns known: relative error {err:.1e} (tolerance 1e-12)")
    assert err <= 1e-12
    with pytest.raises(ValueError, match="known columns"):
        BorderedSystem(solve, n, H, N, sp.csr_matrix(B[:, [0, 5, 6]]),
                       sp.csr_matrix(C[[0, 5, 6]]), known[:2])  # fmt: skip


def test_known_columns_by_reference_chain_over_borders() -> None:
    """Known columns passed as (block, column) references of earlier borders, mixed with
    copies and new ones, over three borders: each solves for its new columns only, keeps the
    referenced blocks (no copy) and solves the wanted system."""
    (A, B, C), H, solve, calls = _counted_held_solve(13, [1, 3, 4, 7])
    n = A.shape[0]

    rng = np.random.default_rng(4)
    first = BorderedSystem(solve, n, H, np.array([0, 3, 4, 5, 7]), sp.csr_matrix(B[:, [0, 5]]),
                           sp.csr_matrix(C[[0, 5]]))  # fmt: skip
    block0, _ = first.column_ref(0)
    block1, c1 = first.column_ref(1)
    assert np.shares_memory(block0, block1)  # one solved block
    np.testing.assert_array_equal(first.column(1), block1[:, c1])
    # adds 0, 5, 6 and drops 1, 4: 0 and 5 by reference, dropping 1 as a copy
    N2 = np.array([0, 3, 5, 6, 7], dtype=np.int64)
    known2 = [first.column_ref(0), first.column_ref(1), None, first.column(2), None]
    calls.clear()
    second = BorderedSystem(solve, n, H, N2, sp.csr_matrix(B[:, [0, 5, 6]]),
                            sp.csr_matrix(C[[0, 5, 6]]), known2)  # fmt: skip
    assert second.solved_columns == 2 and calls == [2]
    # adds 0, 2, 5, 6 and drops 1, 3, 4: all but 2 and dropping 3 from the two earlier borders
    N3 = np.array([0, 2, 5, 6, 7], dtype=np.int64)
    known3 = [first.column_ref(0), None, first.column_ref(1), second.column_ref(2),
              second.column_ref(3), None, second.column_ref(4)]  # fmt: skip
    calls.clear()
    third = BorderedSystem(solve, n, H, N3, sp.csr_matrix(B[:, [0, 2, 5, 6]]),
                           sp.csr_matrix(C[[0, 2, 5, 6]]), known3)  # fmt: skip
    assert third.solved_columns == 2 and calls == [2]
    assert np.shares_memory(third.column_ref(0)[0], block0)  # kept by reference
    for system, N in ((second, N2), (third, N3)):
        rhs = rng.standard_normal(n + N.size)
        x_ref = np.linalg.solve(_kkt(A, B, C, N), rhs)
        err = np.linalg.norm(system.solve(rhs) - x_ref) / np.linalg.norm(x_ref)
        print(f"border {N.tolist()} from references: relative error {err:.1e} (tol 1e-12)")
        assert err <= 1e-12
    with pytest.raises(ValueError, match="no column"):
        bad: list = [(block0, 99), None, None, None, None]
        BorderedSystem(solve, n, H, N2, sp.csr_matrix(B[:, [0, 5, 6]]),
                       sp.csr_matrix(C[[0, 5, 6]]), bad)  # fmt: skip
    with pytest.raises(IndexError):
        third.column_ref(7)


def test_refreshed_rows_enter_with_their_new_values() -> None:
    """Held rows whose values changed (refreshed) are solved for with the new values: the
    result is the solution of the system with the new rows, not the held ones."""
    A, B, C = _problem(21)
    n = A.shape[0]
    H = np.array([1, 3, 4, 7], dtype=np.int64)
    K_held = _kkt(A, B, C, H)
    rng = np.random.default_rng(4)
    B_new, C_new = B.copy(), C.copy()
    B_new[:, [3, 7]] += 0.2 * rng.standard_normal((n, 2))  # rows 3 and 7 moved on
    C_new[[3, 7]] += 0.2 * rng.standard_normal((2, n))
    N = np.array([0, 3, 4, 7], dtype=np.int64)  # adds 0, drops 1, refreshes 3 and 7
    E = np.array([0, 3, 7])
    system = BorderedSystem(
        lambda b: np.linalg.solve(K_held, b), n, H, N,
        sp.csr_matrix(B_new[:, E]), sp.csr_matrix(C_new[E]), refresh=np.array([3, 7]),
    )  # fmt: skip
    assert system.border == 3 + 3  # three added, one dropped and two refreshed (dropped)
    rhs = rng.standard_normal(n + N.size)
    B_want, C_want = B.copy(), C.copy()  # row 4 keeps its held values
    B_want[:, E], C_want[E] = B_new[:, E], C_new[E]
    x_ref = np.linalg.solve(_kkt(A, B_want, C_want, N), rhs)
    err = np.linalg.norm(system.solve(rhs) - x_ref) / np.linalg.norm(x_ref)
    print(f"two refreshed rows: relative error {err:.1e} (tolerance 1e-12)")
    assert err <= 1e-12
    with pytest.raises(ValueError, match="held and wanted"):
        BorderedSystem(lambda b: np.linalg.solve(K_held, b), n, H, N,
                       sp.csr_matrix(B_new[:, E]), sp.csr_matrix(C_new[E]),
                       refresh=np.array([1]))  # fmt: skip


def test_dropped_columns_as_one_block() -> None:
    """Every held row refreshed, the columns of dropping them passed as one block (as a step
    that refreshes its rows does): the same solution, and only the added rows are solved for."""
    A, B, C = _problem(31)
    n = A.shape[0]
    H = np.array([1, 3, 4, 7], dtype=np.int64)
    K_held = _kkt(A, B, C, H)
    rng = np.random.default_rng(6)
    B_new, C_new = B + 0.2 * rng.standard_normal(B.shape), C + 0.2 * rng.standard_normal(C.shape)
    N = np.array([0, 3, 4, 7], dtype=np.int64)
    calls: list[int] = []

    def solve(b: np.ndarray) -> np.ndarray:
        calls.append(1 if b.ndim == 1 else b.shape[1])
        return np.linalg.solve(K_held, b)

    U = np.zeros((n + H.size, H.size))
    U[n + np.arange(H.size), np.arange(H.size)] = -1.0
    drops = np.asfortranarray(np.linalg.solve(K_held, U))
    system = BorderedSystem(
        solve, n, H, N, sp.csr_matrix(B_new[:, N]), sp.csr_matrix(C_new[N]),
        refresh=np.array([3, 4, 7]), dropped_columns=drops,
    )  # fmt: skip
    assert system.solved_columns == N.size and calls == [N.size]
    assert system.border == N.size + H.size
    np.testing.assert_array_equal(system.column(N.size + 2), drops[:, 2])
    for j in (-1, system.border):
        with pytest.raises(IndexError, match="column"):
            system.column(j)
    rhs = rng.standard_normal(n + N.size)
    x_ref = np.linalg.solve(_kkt(A, B_new, C_new, N), rhs)
    err = np.linalg.norm(system.solve(rhs) - x_ref) / np.linalg.norm(x_ref)
    print(f"dropped columns as one block: relative error {err:.1e} (tolerance 1e-12)")
    assert err <= 1e-12
    with pytest.raises(ValueError, match="dropped columns"):
        BorderedSystem(solve, n, H, N, sp.csr_matrix(B_new[:, N]), sp.csr_matrix(C_new[N]),
                       refresh=np.array([3, 4, 7]), dropped_columns=drops[:, :2])  # fmt: skip


def test_column_norms_kept_per_block_while_it_lives() -> None:
    """The column norms of a block of solved columns are computed once and kept while the block
    lives; another block, even one at a reused address, gets its own."""
    import gc

    from emcontact.solvers import bordered

    rng = np.random.default_rng(8)
    block = rng.standard_normal((50, 4))
    norms = bordered._column_norms(block)
    np.testing.assert_allclose(norms, np.linalg.norm(block, axis=0), rtol=1e-15)
    assert bordered._column_norms(block) is norms  # kept
    key = id(block)
    del block
    gc.collect()
    assert key not in bordered._NORMS  # forgotten with its block
    other = 2.0 * rng.standard_normal((50, 4))
    np.testing.assert_allclose(
        bordered._column_norms(other), np.linalg.norm(other, axis=0), rtol=1e-15
    )
