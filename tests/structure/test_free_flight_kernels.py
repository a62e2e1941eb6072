"""The compiled loops of the free-flight pass (issue 19, SFW step under 50 ms) against the numpy
formulas they replace: the lattice on the beam (aero.mapping Eq. 1 and its linearised motion),
the ring geometry of the bound system and its segments' kept ring numbering, the bound AIC by
the grid kernel."""

import numpy as np
import pytest

from flexwing.aero import lattice, mapping, system
from flexwing.aero.biot_savart import lattice_normalwash_influence
from flexwing.aero.lattice import aircraft_grids, cross
from flexwing.cases import sfw
from flexwing.structure.assembly import BeamState

# the compiled sums run in the numpy expressions' order but for the einsum over R o: round-off
# of the largest term (unit rotations times offsets of about 1 m)
ROUND = 1e-14


@pytest.fixture(scope="module")
def aircraft():
    return sfw(0.125, n_elements=8, m_chordwise=3)


def _state(ac, seed=0):
    rng = np.random.default_rng(seed)
    p = ac.structure.node_pos_A
    return BeamState(p + 0.01 * rng.standard_normal(p.shape), 0.05 * rng.standard_normal(p.shape))


def test_grid_points_and_velocities_match_the_numpy_formulas(aircraft):
    st = _state(aircraft)
    dq = np.random.default_rng(1).standard_normal(6 * len(st.pos_A))
    for smap in mapping.aircraft_maps(aircraft, {"right_outboard1": 0.05}):
        ra, rb = mapping._arms(smap, st.R)
        w = smap.weight[None, :, None]
        zeta = (1 - w) * (st.pos_A[smap.node_a][None] + ra) + w * (st.pos_A[smap.node_b][None] + rb)
        d = dq.reshape(-1, 6)
        da = d[smap.node_a, :3][None] + cross(d[smap.node_a, 3:][None], ra)
        db = d[smap.node_b, :3][None] + cross(d[smap.node_b, 3:][None], rb)
        np.testing.assert_allclose(mapping.grid_points(smap, st), zeta, rtol=0, atol=ROUND)
        np.testing.assert_allclose(
            mapping.grid_velocities(smap, st, dq), (1 - w) * da + w * db, rtol=0, atol=ROUND
        )


def _numpy_ring_normals_areas(zeta):
    """Unit normals (M, N, 3) and areas (M, N) from the diagonals' cross product, vectorised."""
    d1 = zeta[1:, 1:] - zeta[:-1, :-1]
    d2 = zeta[:-1, 1:] - zeta[1:, :-1]
    n = cross(d1, d2)
    size = np.linalg.norm(n, axis=-1, keepdims=True)
    return n / size, 0.5 * np.linalg.norm(n, axis=-1)


def test_ring_geometry_is_the_three_numpy_functions_bit_for_bit(aircraft):
    for g in aircraft_grids(aircraft, deflections={"left_inboard": -0.1}):
        c, n, a = lattice.ring_geometry(g.zeta_A)
        normal, area = _numpy_ring_normals_areas(g.zeta_A)
        assert np.array_equal(c, lattice.collocation_points(g.zeta_A))
        assert np.array_equal(n, normal)
        assert np.array_equal(a, area)


def test_kept_ring_numbering_is_read_only_and_the_same(aircraft):
    g = aircraft_grids(aircraft)[0]
    m, n = g.shape
    s = lattice.ring_segments(g.zeta_A, offset=7)
    ring, sign = lattice._ring_signs(m, n, 7 + np.arange(m * n).reshape(m, n))
    assert np.array_equal(s.ring, ring) and np.array_equal(s.sign, sign)
    assert not s.ring.flags.writeable and not s.sign.flags.writeable
    idx = np.arange(m * n).reshape(m, n)[::-1]  # a given numbering is not kept
    assert np.array_equal(lattice.ring_segments(g.zeta_A, ring_index=idx).ring[:n, 0], idx[0])


def test_bound_aic_by_the_grid_kernel_matches_the_segment_list(monkeypatch, aircraft):
    sysm = system.build_system(aircraft_grids(aircraft))
    zetas, mirrors = [g.zeta_A for g in sysm.grids], [g.mirror for g in sysm.grids]
    ref = lattice_normalwash_influence(
        sysm.colloc_A, sysm.normal_A, zetas, mirrors, sysm.n_rings, 1e-6,
        segments=sysm.segments_all,
    )  # fmt: skip
    monkeypatch.setattr(system, "BOUND_GRID_ABOVE", 0)
    # the two kernels sum the same segments in another order: round-off of max |A|
    np.testing.assert_allclose(
        system.bound_aic(sysm, 1e-6), ref, rtol=0, atol=1e-13 * np.abs(ref).max()
    )


def _numpy_distribute(system, f_seg, f_ring):
    """The grid-node and strip forces of every surface, vectorised (the compiled loop's oracle)."""
    from flexwing.aero import forces

    nodes, strips = [], []
    for fs, fc, fr in forces._surface_blocks(system, f_seg, f_ring):
        m, n = fr.shape[:2]
        out = np.zeros((m + 1, n + 1, 3))
        out[:, :-1] += 0.5 * fs
        out[:, 1:] += 0.5 * fs
        out[:-1, :] += 0.5 * fc
        out[1:, :] += 0.5 * fc
        for di in (0, 1):
            for dj in (0, 1):
                out[di : m + di, dj : n + dj] += 0.25 * fr
        strip = fs.sum(0) + fr.sum(0)
        chord_lines = fc.sum(0)  # (n + 1, 3)
        strip += 0.5 * (chord_lines[:-1] + chord_lines[1:])
        nodes.append(out)
        strips.append(strip)
    return tuple(nodes), tuple(strips)


def test_joukowski_sums_and_distribution_compiled_match_numpy(aircraft):
    from flexwing.aero import forces

    sysm = system.build_system(aircraft_grids(aircraft))
    rng = np.random.default_rng(3)
    f_seg = rng.standard_normal((len(sysm.segments), 3))
    f_ring = rng.standard_normal((sysm.n_rings, 3))
    mid = 0.5 * (sysm.segments.a + sysm.segments.b)
    ref = np.array([0.3, -0.1, 0.2])
    moment = cross(mid - ref, f_seg).sum(0)
    # row after row against numpy's reduction: round-off of the terms' sum
    np.testing.assert_allclose(forces._moment_kernel(mid, f_seg, ref), moment, rtol=1e-13)
    for got, want in zip(
        forces._distribute(sysm, f_seg, f_ring),
        _numpy_distribute(sysm, f_seg, f_ring),
        strict=True,
    ):
        for g, w in zip(got, want, strict=True):
            np.testing.assert_allclose(g, w, rtol=0, atol=1e-14 * np.abs(w).max())


def test_step_inertia_kernel_is_the_three_kernels_bit_for_bit(aircraft):
    """One body loop for Q_inertia(y, a - g), the weight M g and the momenta: the same sums."""
    from flexwing.structure import body_frame as bf
    from flexwing.structure.frame_kernels import step_inertia_kernel
    from flexwing.structure.inertia import inertia_bodies, inertia_forces, momenta

    s = aircraft.structure
    bo = inertia_bodies(s)
    st = _state(aircraft, 4)
    rng = np.random.default_rng(5)
    y, a = rng.standard_normal(s.n_dof), rng.standard_normal(s.n_dof)
    g6 = bf.gravity_field(np.array([0.3, 0.0, -9.8]), s.n_nodes)
    q, w, P, H = step_inertia_kernel(
        st.R, st.pos_A, y, a - g6, g6, bo.n1, bo.n2, bo.W, bo.Lam0, bo.M0
    )
    assert np.array_equal(q, inertia_forces(bo, st.R, y, a - g6))
    assert np.array_equal(w, bf._weight(bo, st.R, g6))
    P0, H0 = momenta(bo, st.pos_A, st.R, y)
    assert np.array_equal(P, P0) and np.array_equal(H, H0)


def test_small_bordered_tangent_factorised_dense_solves_as_the_schur_complement():
    """A free-flight tangent of at most DENSE_FACTOR_ROWS rows: its dense LU gives the step of
    the sparse LU with the rigid rows' Schur complement (to round-off of the condition), and an
    exactly singular one raises as the sparse LU does."""
    import scipy.sparse as sp

    from flexwing.errors import ConvergenceError
    from flexwing.structure import body_frame as bf

    rng = np.random.default_rng(7)
    n, k = 60, 6
    A = sp.random(n, n, density=0.1, random_state=8) + 10.0 * sp.eye(n)
    B, C = rng.standard_normal((n, k)), rng.standard_normal((k, n))
    D = 5.0 * np.eye(k)
    S = sp.bmat([[A, sp.csr_matrix(B)], [sp.csr_matrix(C), sp.csr_matrix(D)]]).tocsr()
    r = rng.standard_normal(n + k)
    dense = bf._Factor.of(S, k)
    assert dense.dense is not None
    np.testing.assert_allclose(S @ dense.solve(r), -r, rtol=0, atol=1e-12)
    sparse_rows = bf.DENSE_FACTOR_ROWS
    try:
        bf.DENSE_FACTOR_ROWS = 0
        schur = bf._Factor.of(S, k)
    finally:
        bf.DENSE_FACTOR_ROWS = sparse_rows
    assert schur.dense is None
    np.testing.assert_allclose(dense.solve(r), schur.solve(r), rtol=0, atol=1e-12)
    singular = S.tolil()
    singular[3, :] = 0.0
    with pytest.raises(ConvergenceError):
        bf._Factor.of(singular.tocsr(), k)


def test_rigid_modes_kernel_is_modal_rigid_body_modes(aircraft):
    from flexwing.structure import body_frame as bf
    from flexwing.structure.modal import rigid_body_modes

    st = _state(aircraft, 9)
    assert np.array_equal(bf.rigid_body_modes(aircraft.structure, st),
                          rigid_body_modes(aircraft.structure, st))  # fmt: skip
