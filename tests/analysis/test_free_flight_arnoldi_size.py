"""The rigid-root search sizes its Krylov space by what the last search found (issue 19: the
SFW's later searches find ~20 eigenvalues, not the 64 the first asked for)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from flexwing.analysis import free_flight


def test_the_next_search_asks_for_about_as_many_as_the_last_found(monkeypatch):
    rng = np.random.default_rng(0)
    Q = np.linalg.qr(rng.standard_normal((400, 400)))[0]
    z_all = np.linspace(-8.0, 8.0, 400)  # 25 in the disc |z| <= 0.5
    A = Q @ np.diag(z_all) @ Q.T
    model = SimpleNamespace(state_space=lambda V, rho: SimpleNamespace(A=A, dt=0.01))
    monkeypatch.setattr(free_flight, "_search_disc", lambda dt, V, c, w: (0.0, 0.5))
    tr = free_flight._Tracker(model, None, None, [], 1.0, 6, omega_rigid_max=1.0)
    inside = np.sort(z_all[np.abs(z_all) <= 0.5])
    for _ in range(2):
        z = tr.roots(30.0, 1.225).z
        # every eigenvalue in the disc, to the Arnoldi tolerance (1e-10 relative)
        assert np.allclose(np.sort(z.real), inside, atol=1e-8)
        assert tr.arnoldi_k == max(free_flight.ARNOLDI_MIN_K, int(1.25 * len(inside)) + 4)
    assert tr.arnoldi_k < 64
