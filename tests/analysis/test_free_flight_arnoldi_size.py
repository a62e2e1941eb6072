"""The rigid-root search sizes its Krylov space by the last search's eigenvalues that lie in
its own disc (issue 19: the SFW's later searches find ~20 eigenvalues, not the 55 the first
found at 24 m/s, nor the 64 it asked for)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from flexwing.analysis import free_flight


def _tracker(A, monkeypatch, disc=(0.0, 0.5)):
    model = SimpleNamespace(state_space=lambda V, rho: SimpleNamespace(A=A, dt=0.01))
    monkeypatch.setattr(free_flight, "_search_disc", lambda dt, V, c, w: disc)
    return free_flight._Tracker(model, None, None, [], 1.0, 6, omega_rigid_max=1.0)


def test_the_next_search_asks_for_about_as_many_as_the_last_found_in_its_disc(monkeypatch):
    rng = np.random.default_rng(0)
    Q = np.linalg.qr(rng.standard_normal((400, 400)))[0]
    z_all = np.linspace(-8.0, 8.0, 400)  # 25 in the disc |z| <= 0.5
    A = Q @ np.diag(z_all) @ Q.T
    tr = _tracker(A, monkeypatch)
    asked = []
    search = free_flight._nearest_eigenvalues
    monkeypatch.setattr(free_flight, "_nearest_eigenvalues",
                        lambda A, s, r, k: asked.append(k) or search(A, s, r, k))  # fmt: skip
    inside = np.sort(z_all[np.abs(z_all) <= 0.5])
    for _ in range(2):
        z = tr.roots(30.0, 1.225).z
        # every eigenvalue in the disc, to the Arnoldi tolerance (1e-10 relative)
        assert np.allclose(np.sort(z.real), inside, atol=1e-8)
    assert asked == [tr.arnoldi_k, max(free_flight.ARNOLDI_MIN_K, int(1.25 * len(inside)) + 4)]
    assert asked[1] < 64


def test_the_size_counts_the_last_eigenvalues_inside_the_new_disc(monkeypatch):
    tr = _tracker(np.eye(3), monkeypatch)
    assert tr.krylov_size(0.0, 1.0) == tr.arnoldi_k  # no search yet: the first size
    tr.last_z = np.concatenate([0.5 * np.exp(1j * np.linspace(0, 6, 40)), 3.0 + np.arange(30)])
    assert tr.krylov_size(0.0, 1.0) == int(1.25 * 40) + 4  # the 40 on |z| = 0.5
    assert tr.krylov_size(0.0, 0.4) == free_flight.ARNOLDI_MIN_K  # none inside: the least
    assert tr.krylov_size(20.0, 10.0) == int(1.25 * 21) + 4  # z = 10 .. 30 of the rest
