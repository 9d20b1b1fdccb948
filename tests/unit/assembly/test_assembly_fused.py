"""The fused kernel (cell values added straight into the global arrays, tile by tile) against its
twin, the per-cell reference kernels and their scatter; the tile colouring and the CSR offsets
it relies on."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from emcontact.assembly.colouring import tile_colouring
from emcontact.assembly.fused_kernel import assemble_cells
from emcontact.assembly.internal_force import (
    ForceMode,
    element_forces,
    scatter_matrix,
    scatter_vector,
)
from emcontact.assembly.sparsity import node_block_offsets
from emcontact.assembly.system import InternalForceAssembler, MatrixCombination
from tests.conftest import block_model


def _model(dim: int, material: str):
    return block_model(dim, material, [7, 5] if dim == 2 else [5, 3, 2])


@pytest.mark.parametrize("tile", [1, 3, 64])
@pytest.mark.parametrize("dim", [2, 3])
def test_tiles_of_one_colour_share_no_node(dim, tile) -> None:
    model = _model(dim, "neo_hookean")
    cells = model.bodies[0].cells
    tc = tile_colouring(cells, model.n_nodes, tile)
    assert np.array_equal(np.sort(tc.order), np.arange(cells.shape[0]))
    assert tc.tile_ptr[0] == 0 and tc.tile_ptr[-1] == cells.shape[0]
    assert tc.colour_ptr[0] == 0 and tc.colour_ptr[-1] == tc.tile_ptr.shape[0] - 1
    for k in range(tc.colour_ptr.shape[0] - 1):
        owner = np.full(model.n_nodes, -1)
        for t in range(tc.colour_ptr[k], tc.colour_ptr[k + 1]):
            tile_cells = tc.order[tc.tile_ptr[t] : tc.tile_ptr[t + 1]]
            assert np.all(np.diff(tile_cells) == 1)  # consecutive cells, ascending
            nodes = np.unique(cells[tile_cells])
            assert np.all(owner[nodes] == -1), "two tiles of one colour share a node"
            owner[nodes] = t


@pytest.mark.parametrize("dim", [2, 3])
def test_node_block_offsets_reproduce_positions(dim) -> None:
    model = _model(dim, "neo_hookean")
    asm = InternalForceAssembler(model)
    b = model.bodies[0]
    pos = asm.pattern.positions[0]
    off = node_block_offsets(asm.pattern, b.cell_dofs, pos, dim)
    rows = asm.pattern.indptr[b.cell_dofs]
    nen = b.cells.shape[1]
    for c in (0, b.cells.shape[0] - 1):
        for a in range(nen):
            for i in range(dim):
                for bb in range(nen):
                    for k in range(dim):
                        got = rows[c, a * dim + i] + off[c, a, bb] + k
                        assert got == pos[c, a * dim + i, bb * dim + k]
    with pytest.raises(ValueError, match="node blocks"):
        node_block_offsets(asm.pattern, b.cell_dofs, pos[:, ::-1, :].copy(), dim)


def _reference(model, pattern, mode, ua, ub, tangent):
    dim = model.dim
    f = np.zeros(model.n_dofs)
    data = np.zeros(pattern.indices.shape[0])
    for k, b in enumerate(model.bodies):
        n_e = b.cell_dofs.shape[1]
        fe = np.zeros((b.mesh.n_cells, n_e))
        ke = np.zeros((b.mesh.n_cells, n_e, n_e))
        st = np.zeros(b.mesh.n_cells, dtype=np.int64)
        element_forces(
            int(mode), b.material_model, b.lame_lambda, b.shear_modulus, b.cells,
            b.geometry.dNdX, b.geometry.wdV, ua.reshape(-1, dim), ub.reshape(-1, dim), tangent,
            fe, ke, st,
        )  # fmt: skip
        assert not st.any()
        scatter_vector(b.cell_dofs, fe, f)
        scatter_matrix(pattern.positions[k], ke, data)
    return f, data


def _fused(model, asm, mode, ua, ub, tangent, parallel, tile):
    dim = model.dim
    f = np.zeros(model.n_dofs)
    data = np.zeros(asm.pattern.indices.shape[0])
    for k, b in enumerate(model.bodies):
        lay = asm.layouts[k]
        st = np.ones(b.mesh.n_cells, dtype=np.int64)
        assemble_cells(
            int(mode), b.material_model, b.lame_lambda, b.shear_modulus, b.cells,
            b.geometry.dNdX, b.geometry.wdV, ua.reshape(-1, dim), ub.reshape(-1, dim), tangent,
            tile_colouring(b.cells, model.n_nodes, tile), lay.cell_dofs, asm._indptr,
            lay.offsets, f, data, st, parallel,
        )  # fmt: skip
        assert not st.any()
    return f, data


@pytest.mark.parametrize("mode", list(ForceMode))
@pytest.mark.parametrize("material", ["saint_venant_kirchhoff", "neo_hookean"])
@pytest.mark.parametrize("dim", [2, 3])
def test_fused_kernel_matches_reference_kernels(dim, material, mode, rng) -> None:
    model = _model(dim, material)
    asm = InternalForceAssembler(model)
    X = model.reference
    ua = 0.03 * rng.standard_normal(X.shape).ravel()
    ub = ua + 0.02 * rng.standard_normal(X.shape).ravel()
    f_ref, K_ref = _reference(model, asm.pattern, mode, ua, ub, True)
    results = [
        _fused(model, asm, mode, ua, ub, True, parallel, tile)
        for parallel in (False, True)
        for tile in (2, 5)
    ]
    for f, K in results:
        assert np.abs(f - f_ref).max() <= 1e-13 * np.abs(f_ref).max()
        assert np.abs(K - K_ref).max() <= 1e-13 * np.abs(K_ref).max()
    # the tile colouring fixes the summation order: parallel and serial agree bit for bit
    for j in (0, 1):
        assert np.array_equal(results[j][0], results[j + 2][0])
        assert np.array_equal(results[j][1], results[j + 2][1])
    f_only, K_untouched = _fused(model, asm, mode, ua, ub, False, True, 2)
    assert np.array_equal(f_only, results[2][0])
    assert not K_untouched.any()
    f_asm, K_asm, bad = asm.assemble(mode, ua, ub, True)
    assert bad is None and K_asm is not None
    assert np.abs(f_asm - f_ref).max() <= 1e-13 * np.abs(f_ref).max()
    assert np.abs(K_asm.data - K_ref).max() <= 1e-13 * np.abs(K_ref).max()


def test_fused_kernel_reports_inverted_cells_and_adds_nothing_for_them() -> None:
    model = _model(3, "neo_hookean")
    asm = InternalForceAssembler(model)
    X = model.reference
    u = np.zeros(X.shape)
    b = model.bodies[0]
    corner = b.cells[4, 6]
    u[corner] = -3.0 * (X[corner] - X[b.cells[4, 0]])  # folds cell 4 (and its neighbours)
    _, K, bad = asm.assemble(ForceMode.ENDPOINT, u.ravel(), u.ravel(), True)
    assert bad is not None and K is None
    cells_with_corner = np.flatnonzero((b.cells == corner).any(axis=1))
    assert bad.cell in cells_with_corner
    st = asm._status[0]
    assert set(np.flatnonzero(st)) <= set(cells_with_corner)


@pytest.mark.parametrize("dim", [2, 3])
def test_assembled_tangent_pattern_is_canonical(dim) -> None:
    """The stepper marks its Newton matrix on this pattern canonical without checking."""
    asm = InternalForceAssembler(_model(dim, "neo_hookean"))
    K = asm.pattern.empty_matrix()
    fresh = sp.csr_matrix((K.data, K.indices.copy(), K.indptr.copy()), shape=K.shape)
    assert fresh.has_canonical_format  # computed from the arrays (sorted, no duplicates)


@pytest.mark.parametrize("dim", [2, 3])
def test_combined_assembly_is_the_newton_matrix(dim, rng) -> None:
    """w K + c B written by the assembly pass equals the combination of the plain tangent."""
    model = _model(dim, "neo_hookean")
    asm = InternalForceAssembler(model)
    X = model.reference
    ua = 0.03 * rng.standard_normal(X.shape).ravel()
    ub = ua + 0.02 * rng.standard_normal(X.shape).ravel()
    f, K, bad = asm.assemble(ForceMode.DISCRETE_GRADIENT, ua, ub, True)
    assert K is not None and bad is None
    f, K_plain = f.copy(), K.copy()
    assert not np.shares_memory(K.data, K_plain.data)  # K is the assembler's buffer
    B = rng.standard_normal(K.nnz)
    out = np.full(K.nnz, np.nan)
    w, c = 0.25, 40.0
    f2, A, bad = asm.assemble(
        ForceMode.DISCRETE_GRADIENT, ua, ub, True, MatrixCombination(w, c, B, out)
    )
    assert bad is None and A is not None and np.shares_memory(A.data, out)
    assert np.array_equal(f2, f)
    expected = w * K_plain.data + c * B
    assert np.abs(A.data - expected).max() <= 1e-14 * np.abs(expected).max()
    assert np.array_equal(A.indices, K_plain.indices) and np.array_equal(A.indptr, K_plain.indptr)
    # the assembler's own tangent buffer is left as it was
    assert np.array_equal(K.data, K_plain.data)


def test_a_repeated_force_only_call_returns_the_same_force(monkeypatch, rng) -> None:
    """The force of the last force-only call is returned again (a copy) for the same mode and
    displacements, and evaluated afresh when any of them changes."""
    import emcontact.assembly.system as system

    model = _model(3, "neo_hookean")
    asm = InternalForceAssembler(model)
    n = model.n_dofs
    ua, ub = 1e-2 * rng.standard_normal(n), 1e-2 * rng.standard_normal(n)
    mode = ForceMode.DISCRETE_GRADIENT
    changed = ((ForceMode.MIDPOINT, ua, ub), (mode, ua, ub + 1e-9), (mode, ua + 1e-9, ub))
    fresh = [InternalForceAssembler(model).assemble(*args, False)[0] for args in changed]
    calls: list[int] = []
    kernel = system.assemble_cells

    def counted(*args, **kwargs):
        calls.append(1)
        return kernel(*args, **kwargs)

    monkeypatch.setattr(system, "assemble_cells", counted)
    f1, K, bad = asm.assemble(mode, ua, ub, False)
    assert K is None and bad is None and len(calls) == 1
    f1_kept = f1.copy()
    f1[:] = 0.0  # the caller's array is its own
    f2, _, _ = asm.assemble(mode, ua.copy(), ub.copy(), False)
    assert len(calls) == 1 and np.array_equal(f2, f1_kept)
    for args, expected in zip(changed, fresh, strict=True):
        f3, _, _ = asm.assemble(*args, False)
        assert np.array_equal(f3, expected)
    assert len(calls) == 4
    f4, K4, _ = asm.assemble(mode, ua + 1e-9, ub, True)  # a tangent is always assembled
    assert K4 is not None and len(calls) == 5 and np.array_equal(f4, f3)
