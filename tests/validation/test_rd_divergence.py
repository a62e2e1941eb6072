"""A1 (docs/references.md; Simpson & Palacios 2015 sec. III.A, Fig. 3): static divergence of the
Ricketts & Doggett wings, mirrored at the tunnel wall, rho = 1 kg/m3.

Issue 4 asks: q_D from the Divergence Index projection of nonlinear static solutions and from the
linear eigenvalue of K_s - q K_a agree within 3 %, fall monotonically with forward sweep, and the
unswept value is plausible (Fig. 3: 0-10 kPa over 0 to -30 deg; strip theory ~8-9 kPa at 0 deg,
the 3-D lattice with tip loss is lower); and the reported q_D changes by < 1 % on the next mesh
refinement.

Converged mesh (measured, -15 deg, linear q_D): the beam is converged at 10 elements (10 -> 20
at 80 lattice strips: +0.01 %); chordwise panels 4 -> 8: -0.07 %; the spanwise lattice converges
at first order in the strip width (20 -> 40 -> 80 -> 160 strips: 2256, 2298, 2318, 2329 Pa), so
80 strips (10 elements x 8 strips) is the first level whose next refinement changes q_D by
< 1 % (+0.48 %). The case's default 20 elements x 1 strip is 3 % low.
"""

import numpy as np
import pytest

from flexwing.analysis.divergence import divergence, linear_divergence
from flexwing.cases import ricketts_doggett
from flexwing.plot.divergence import plot_divergence_fit, plot_divergence_sweep

SWEEPS = (0.0, -7.5, -15.0, -20.0, -30.0)
MESH = {"n_elements": 10, "m_chordwise": 4, "n_span_per_element": 8}  # converged (see above)


@pytest.fixture(scope="module")
def table():
    return {sw: divergence(ricketts_doggett(sw, **MESH)) for sw in SWEEPS}


@pytest.mark.slow
def test_di_and_linear_agree_and_fall_with_forward_sweep(table, tmp_path):
    rows = [(sw, r.q_divergence_pa, r.q_divergence_linear_pa, r.ratio) for sw, r in table.items()]
    print("\nsweep (deg)  q_D DI (Pa)  q_D linear (Pa)  DI/linear  R2_min")
    for (sw, qdi, qlin, ratio), r in zip(rows, table.values(), strict=True):
        print(f"{sw:10.1f}  {qdi:11.1f}  {qlin:15.1f}  {ratio:9.4f}  {r.fit_r2:.6f}")
    for sw, r in table.items():
        assert r.ratio == pytest.approx(1.0, abs=0.03), sw
        assert r.fit_r2 > 0.99, sw
    q_di = np.array([r[1] for r in rows])
    q_lin = np.array([r[2] for r in rows])
    assert np.all(np.diff(q_di) < 0) and np.all(np.diff(q_lin) < 0)
    assert 5e3 < q_di[0] < 10e3  # Fig. 3 range; strip theory 8-9 kPa
    assert np.all((q_di > 0) & (q_di < 10e3))
    plot_divergence_sweep(SWEEPS, q_di, q_lin, tmp_path / "qd_sweep.png")
    plot_divergence_fit(table[-15.0], tmp_path / "fit.png")
    assert (tmp_path / "qd_sweep.png").exists() and (tmp_path / "fit.png").exists()


def test_minus_15_deg_quick():
    """The same check on one wing at a coarser lattice (40 strips), in the default run."""
    r = divergence(
        ricketts_doggett(-15, n_elements=10, m_chordwise=4, n_span_per_element=4),
        alphas_deg=(0.25, 0.5),
    )
    assert r.ratio == pytest.approx(1.0, abs=0.03)
    assert 1e3 < r.q_divergence_pa < 4e3


@pytest.fixture(scope="module")
def converged_minus_15_linear_pa():
    """The linear q_D of the -15 deg wing on the converged mesh, once for every refinement."""
    return linear_divergence(ricketts_doggett(-15, **MESH)).q_divergence_pa


@pytest.mark.slow
@pytest.mark.parametrize(
    "refined",
    [
        {"n_elements": 20, "m_chordwise": 4, "n_span_per_element": 4},  # beam, same lattice
        {"n_elements": 10, "m_chordwise": 8, "n_span_per_element": 8},  # chordwise
        {"n_elements": 10, "m_chordwise": 4, "n_span_per_element": 16},  # spanwise
    ],
    ids=["beam", "chordwise", "spanwise"],
)
def test_mesh_convergence(converged_minus_15_linear_pa, refined):
    """The reported q_D (converged mesh) changes by < 1 % on the next refinement of the beam, the
    chordwise and the spanwise lattice (linear q_D; DI equals it within 0.2 % at that mesh)."""
    q0 = converged_minus_15_linear_pa
    q1 = linear_divergence(ricketts_doggett(-15, **refined)).q_divergence_pa
    print(f"\n-15 deg: q_D {q0:.1f} Pa -> {q1:.1f} Pa ({100 * (q1 / q0 - 1):+.2f} %) for {refined}")
    assert abs(q1 / q0 - 1) < 0.01
