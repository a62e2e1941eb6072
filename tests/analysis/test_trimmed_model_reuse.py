"""The trimmed study's per-speed work without repeats (issue 19): its trims skip the rigid
lattice's CL (one VLM solve a speed; the study reads only the trim and its deformed state), and
each model computes the mass matrix and the lattice maps once, sharing them between the basis,
the modal mass, Z and the transfer stiffness. Each equals the fresh computation."""

from __future__ import annotations

import importlib

import numpy as np

from flexwing.analysis import trimmed
from flexwing.cases.sfw import sfw
from flexwing.coupling.trim import trim_sweep
from flexwing.linear.assemble import coupled_model
from flexwing.linear.beam import linear_beam
from flexwing.structure.assembly import reference_state

trim_module = importlib.import_module("flexwing.coupling.trim")  # not the package's trim()


def _small():
    return sfw(0.2, n_elements=5, m_chordwise=2)


def test_trims_without_the_rigid_lift_are_the_same_trims(monkeypatch):
    ac = _small()
    calls = [0]
    real = trim_module.aero_loads

    def counting(*a, **k):
        calls[0] += 1
        return real(*a, **k)

    monkeypatch.setattr(trim_module, "aero_loads", counting)
    full = trim_sweep(ac, [30.0, 32.0], 1.225)
    n_full, calls[0] = calls[0], 0
    lean = trim_sweep(ac, [30.0, 32.0], 1.225, rigid_lift=False)
    assert calls[0] == n_full - 2  # one VLM solve a speed fewer
    for a, b in zip(full, lean, strict=True):
        assert np.isfinite(a.equilibrium.CL_rigid) and np.isnan(b.equilibrium.CL_rigid)
        assert (a.alpha_deg, a.elevon_deg, a.thrust_N) == (b.alpha_deg, b.elevon_deg, b.thrust_N)
        assert np.array_equal(a.equilibrium.state.pos_A, b.equilibrium.state.pos_A)
        assert a.equilibrium.CL == b.equilibrium.CL


def test_model_about_trim_with_shared_mass_and_maps_is_the_fresh_model():
    ac = _small()
    tr = trim_sweep(ac, [30.0], 1.225, rigid_lift=False)[0]
    basis = linear_beam(ac.structure, reference_state(ac.structure), 8)
    shared = trimmed.model_about_trim(ac, tr, basis, 2.0, 0.01, 2, 0, ())
    state = tr.equilibrium.state
    a = np.radians(tr.alpha_deg)
    fresh = coupled_model(  # every term built by itself, as before the sharing
        ac, basis.n, 2.0, 0.01, 2, state=state, V_dir_A=(np.cos(a), 0.0, np.sin(a)),
        deflections={e: float(np.radians(tr.elevon_deg)) for e in tr.elevons},
        load_stiffness=trimmed.thrust_stiffness(ac.structure.n_dof, 0, tr.thrust_N),
        basis=trimmed.trim_basis(ac, basis, state), controls=(),
    )  # fmt: skip
    for name in ("M", "K", "Phi"):
        assert np.array_equal(getattr(shared.beam, name), getattr(fresh.beam, name))
    assert np.array_equal(shared.Z, fresh.Z) and np.array_equal(shared.K_load, fresh.K_load)
    # no control surface kept: no lattice maps built for them, the terms zero-width
    assert shared.Z_delta.shape == (3 * shared.uvlm.n_points, 0) and shared.control_names == []
    A_shared = shared.state_space(30.0, 1.225).A
    A_fresh = fresh.state_space(30.0, 1.225).A
    assert np.array_equal(np.asarray(A_shared), np.asarray(A_fresh))  # bit for bit


def test_wake_geometry_products_by_blas_are_the_einsum_ones():
    from flexwing.linear.assemble import trailing_edge_rows, wake_geometry_terms

    ac = _small()
    tr = trim_sweep(ac, [30.0], 1.225, rigid_lift=False)[0]
    basis = linear_beam(ac.structure, reference_state(ac.structure), 8)
    m = trimmed.model_about_trim(ac, tr, basis, 2.0, 0.01, 2, 0, ())
    uv, Z_te = m.uvlm, trailing_edge_rows(m.uvlm, m.Z)
    Kw = wake_geometry_terms(uv, m.TfPhi, Z_te)[1]
    want = np.einsum("ip,kpj->kij", m.TfPhi, uv.F_wake_geom @ Z_te)  # the form it replaced
    # the same products summed in BLAS's order: round-off of the sums (~1e-15 relative)
    assert np.abs(Kw - want).max() <= 1e-13 * np.abs(want).max()


READY = """
from flexwing.analysis import trimmed
trimmed._numba_target_ready()
print(trimmed._numba_threads_started(), trimmed._start_method())
"""


def test_numba_target_made_ready_before_the_fork_starts_no_thread():
    """``start_workers`` initialises numba's CPU target before it forks (the workers inherit
    it, ~0.3 CPU-s each): that starts no thread, so the pool still forks."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", READY], capture_output=True, text=True,
                         timeout=300, check=True).stdout.split()  # fmt: skip
    assert out == ["False", "fork"]
