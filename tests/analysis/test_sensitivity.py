"""Design sensitivities (analysis/sensitivity.py) against central finite differences of fresh
analyses of the changed case (``apply_design``), on small meshes.

Step study (relative error |FD / exact - 1| of central differences, steps h = 1e-2 .. 1e-6 on
the scale factors; R&D n_elements=6, m_chordwise=4, wake 5 chords, rho = 1; figures of
docs/sensitivity.md, run 2026-12-23):

    output                 variable                 1e-2    1e-3    1e-4    1e-5    1e-6
    RD 0 frequency:1       stiffness.EI2            1.3e-05 1.0e-07 3.5e-08 2.0e-06 1.5e-05
    RD 0 frequency:3       stiffness.GJ             1.3e-05 1.3e-07 1.2e-09 2.7e-11 1.8e-09
    RD 0 divergence_q      stiffness.GJ             4.1e-09 4.8e-09 4.3e-07 7.0e-06 1.4e-05
    RD 0 tip_displacement  stiffness.EI2[2]         1.0e-04 1.2e-06 2.0e-06 4.8e-06 1.1e-04
    RD 0 flutter_speed     mass_per_length          8.3e-05 2.9e-06 2.1e-06 2.1e-06 1.3e-06
    RD -15 divergence_q    stiffness.EI2[2]         8.0e-05 4.4e-07 6.1e-06 1.9e-04 1.2e-03
    RD -15 flutter_speed   stiffness.GJ             1.3e-04 3.7e-06 2.5e-06 2.3e-06 2.2e-06

Truncation (h^2) above 1e-3, round-off of the eigen-solutions below 1e-4 (1e-5 for the flutter
onset, whose Newton converges Re lambda to 1e-12 |lambda|): 1e-4 relative holds at h = 1e-3 for
every kind (h = 1e-4 for the flutter onset), the steps used here.
"""

import json

import numpy as np
import pytest

from flexwing.analysis import sensitivity as S
from flexwing.analysis.divergence import aero_stiffness
from flexwing.cases import get_case
from flexwing.cli import main
from flexwing.errors import CaseError

SMALL = {"n_elements": 6, "m_chordwise": 4}
RTOL = 1e-4  # the bar; the step study above shows 1e-6 at these steps
PATHS = [
    "beams.0.stiffness.GJ",
    "beams.0.stiffness.EI2",
    "beams.0.stiffness.EI2[2]",
    "beams.0.mass_per_length",
    "beams.0.inertia",
]


@pytest.fixture(scope="module", params=[0.0, -15.0], ids=["rd0", "rd-15"])
def rd(request):
    return get_case("ricketts-doggett", {**SMALL, "sweep_deg": request.param})


def central(f, path: str, x0: float, h: float) -> float:
    """(f(x0 (1 + h)) - f(x0 (1 - h))) / (2 h x0) on a fresh case per point."""
    return (f({path: x0 * (1 + h)}) - f({path: x0 * (1 - h)})) / (2 * h * x0)


def assert_close(exact: float, fd: float, scale: float, what: str) -> None:
    """Relative agreement, or absolute against ``scale`` for a derivative that is ~0."""
    assert abs(fd - exact) <= RTOL * max(abs(exact), scale), (what, exact, fd)


@pytest.mark.parametrize(
    "mode, paths",
    [(1, PATHS[1:4]), (3, ["beams.0.stiffness.GJ", "beams.0.inertia"])],
    ids=["bending", "torsion"],
)
def test_frequency_derivatives_match_central_differences(rd, mode, paths):
    vs = S.parse_variables(rd, paths)
    r = S.frequency_sensitivity(rd, mode, vs)
    for p in paths:
        fd = central(lambda d: S.frequency_sensitivity(S.apply_design(rd, d), mode, vs[:1]).value,
                     p, 1.0, 1e-3)  # fmt: skip
        assert_close(r.gradient[p], fd, 1e-3 * r.value, p)


def test_flutter_onset_derivative_matches_central_differences(rd):
    vs = S.parse_variables(rd, PATHS)
    r = S.flutter_sensitivity(rd, vs, np.arange(40.0, 101.0, 10.0), rho=1.0, wake_chords=5)
    # the onset is the Newton root Re lambda = 0, far inside the bisection bracket
    assert abs(r.value - r.extra["bisected_speed_ms"]) < 0.02
    model = S.flutter_model(rd, None, 5)
    start = S.solve_onset(model, 1.0, r.value, 2j * np.pi * r.extra["frequency_hz"])
    assert abs(start.speed_ms - r.value) < 1e-8 * r.value
    assert start.iterations <= 6  # stops at the round-off floor, not after max_iter
    far = S.solve_onset(model, 1.0, 0.8 * r.value, start.point.lam, start.point.v)
    assert abs(far.speed_ms - r.value) < 1e-8 * r.value  # capped steps: the same crossing

    def onset(d):
        m = S.flutter_model(S.apply_design(rd, d), None, 5)
        return S.solve_onset(m, 1.0, start.speed_ms, start.point.lam, start.point.v).speed_ms

    for p in PATHS:
        assert_close(r.gradient[p], central(onset, p, 1.0, 1e-4), 0.0, p)


def test_divergence_and_tip_displacement_derivatives(rd):
    paths = ["beams.0.stiffness.GJ", "beams.0.stiffness.GJ[0]", "beams.0.stiffness.EI2[2]"]
    vs = S.parse_variables(rd, paths)
    Ka = aero_stiffness(rd)  # the aerodynamics do not depend on these variables
    rq = S.divergence_sensitivity(rd, vs, Ka)
    rt = S.tip_sensitivity(rd, vs, 30.0, 1.0, 1.0, Ka)
    for p in paths:
        # q_D by the dense QZ scatters by ~1e-10 of itself under round-off (+-1.5e-6 Pa of
        # 7343 at EI2[2], whose exact rate is 1e-7 Pa): a central difference of a ~0 rate is
        # that scatter over 2h (7.5e-4 Pa at h 1e-3, against the floor's 7.3e-4), so a ~0 rate
        # is differenced over h 1e-1 (its curvature ~0 too: 2.1e-6 Pa from the exact rate)
        h = 1e-3 if abs(rq.gradient[p]) > 1e-3 * rq.value else 1e-1
        fq = central(lambda d: S.divergence_q(S.apply_design(rd, d), Ka)[0], p, 1.0, h)
        assert_close(rq.gradient[p], fq, 1e-3 * rq.value, p)
        ft = central(lambda d: S.tip_displacement(S.apply_design(rd, d), 30.0, 1.0, 1.0, Ka)[0],
                     p, 1.0, 1e-3)  # fmt: skip
        assert_close(rt.gradient[p], ft, 0.0, p)


def test_unswept_divergence_is_torsional():
    """At 0 deg q_D is a torsional divergence: q_D scales with GJ (dq_D/ds_GJ = q_D exactly)
    and does not see the flapwise stiffness."""
    rd = get_case("ricketts-doggett", SMALL)
    vs = S.parse_variables(rd, ["beams.0.stiffness.GJ", "beams.0.stiffness.EI2"])
    r = S.divergence_sensitivity(rd, vs)
    assert r.gradient["beams.0.stiffness.GJ"] == pytest.approx(r.value, rel=1e-8)
    assert abs(r.gradient["beams.0.stiffness.EI2"]) < 1e-8 * r.value


@pytest.fixture(scope="module")
def sfw():
    return get_case("sfw", {"n_elements": 10, "m_chordwise": 4})


def test_sfw_lumped_masses_position_and_value(sfw):
    """Frequency derivatives of the SFW w.r.t. the lumped masses' span position (one-sided at
    their node: Richardson of forward differences), their mass and the wings' EI2."""
    paths = ["mass_span_fraction", "lumped_masses.*.mass", "beams.*.stiffness.EI2"]
    vs = S.parse_variables(sfw, paths)
    r = S.frequency_sensitivity(sfw, 2, vs)

    def f(d):
        return S.frequency_sensitivity(S.apply_design(sfw, d), 2, vs[:1]).value

    h = 1e-3
    fwd = [(f({"mass_span_fraction": 0.1 + k}) - r.value) / k for k in (h, h / 2)]
    assert_close(r.gradient["mass_span_fraction"], 2 * fwd[1] - fwd[0], 0.0, "position")
    assert_close(r.gradient["lumped_masses.*.mass"],
                 central(f, "lumped_masses.*.mass", 80.0, h), 0.0, "mass")  # fmt: skip
    assert_close(r.gradient["beams.*.stiffness.EI2"],
                 central(f, "beams.*.stiffness.EI2", 1.0, h), 0.0, "EI2")  # fmt: skip


def test_moved_lumped_masses_are_the_builders_case(sfw):
    """The lever-rule continuation at a node is the built-in sfw with the masses there."""
    moved = S.apply_design(sfw, {"mass_span_fraction": 0.2})
    ref = get_case("sfw", {"n_elements": 10, "m_chordwise": 4, "mass_span_fraction": 0.2})
    vs = S.parse_variables(sfw, ["lumped_masses.0.mass"])
    for mode in (1, 2, 3):
        a = S.frequency_sensitivity(moved, mode, vs).value
        b = S.frequency_sensitivity(ref, mode, vs).value
        assert a == pytest.approx(b, rel=1e-12)


def test_per_element_gradient_sums_to_the_beams():
    rd = get_case("ricketts-doggett", SMALL)
    vs = S.parse_variables(rd, ["beams.0.stiffness.EI2[*]", "beams.0.stiffness.EI2"])
    assert [v.path for v in vs[:2]] == ["beams.0.stiffness.EI2[0]", "beams.0.stiffness.EI2[1]"]
    g = S.frequency_sensitivity(rd, 1, vs).gradient
    total = sum(g[f"beams.0.stiffness.EI2[{e}]"] for e in range(6))
    assert total == pytest.approx(g["beams.0.stiffness.EI2"], rel=1e-10)


def test_repeated_root_takes_the_cluster_eigenvalues():
    """A section isotropic in bending (EI3 = EI2, equal rotary inertias) has each bending
    frequency twice; d/d(EI2 scale) is the ascending eigenvalues of the cluster's projected
    derivative: 0 for the lower place (the in-plane mode), the flapwise rate for the upper,
    as one-sided differences on the + side show."""
    import dataclasses

    rd = get_case("ricketts-doggett", SMALL)
    st = rd.structure
    K, M = st.stiffness.copy(), st.mass.copy()
    K[:, 5, 5] = K[:, 4, 4]
    M[:, 5, 5] = M[:, 4, 4]
    iso = dataclasses.replace(rd, structure=dataclasses.replace(st, stiffness=K, mass=M))
    vs = S.parse_variables(iso, ["beams.0.stiffness.EI2"])
    low, high = (S.frequency_sensitivity(iso, m, vs) for m in (1, 2))
    assert low.extra["repeated"] == 2 and "repeated root" in low.notes[0]
    h = 1e-4  # the step moves the flapwise root far beyond the cluster's round-off split
    plus = S.apply_design(iso, {"beams.0.stiffness.EI2": 1 + h})
    for r, m in ((low, 1), (high, 2)):
        fd = (S.frequency_sensitivity(plus, m, vs).value - r.value) / h
        assert abs(fd - r.gradient["beams.0.stiffness.EI2"]) <= 1e-4 * high.value, (m, fd)


def test_cli_json_and_bad_path(capsys):
    from click.testing import CliRunner

    args = ["sensitivity", "ricketts-doggett", "--set", "n_elements=6", "--of", "frequency:1",
            "--wrt", "beams.0.stiffness.EI2[*]", "--wrt", "beams.0.mass_per_length",
            "--json"]  # fmt: skip
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    out = json.loads(r.output)
    assert out["unit"] == "Hz" and out["value"] > 0
    assert out["gradient_units"]["beams.0.stiffness.EI2[3]"] == "Hz per scale factor"
    assert set(out["gradient"]) == {f"beams.0.stiffness.EI2[{e}]" for e in range(6)} | {
        "beams.0.mass_per_length"
    }
    bad = CliRunner().invoke(main, args[:7] + ["beams.0.stiffness.EJ"])
    assert bad.exit_code == 2
    line = bad.output.strip()
    assert "\n" not in line and "beams.0.stiffness.EJ" in line and "GJ" in line
    bad = CliRunner().invoke(main, args[:5] + ["flutter", "--wrt", "beams.0.stiffness.GJ"])
    assert bad.exit_code == 2 and "--of" in bad.output
    for of, flag in (("tip_displacement", "--speed"), ("flutter_speed", "--speeds")):
        bad = CliRunner().invoke(main, args[:5] + [of, "--wrt", "beams.0.stiffness.GJ"])
        assert bad.exit_code == 2 and flag in bad.output
    bad = CliRunner().invoke(main, args[:5] + ["frequency:1", "--wrt", "lumped_masses.0.mass"])
    assert bad.exit_code == 2 and "lumped_masses.0.mass" in bad.output


def test_the_last_mode_of_the_mesh_has_a_frequency_derivative():
    """frequency:N up to the mesh's last mode (the cluster search asks for two more modes only
    where the mesh has them); beyond it, an error naming --of and the limit."""
    from flexwing.errors import CaseError

    rd = get_case("ricketts-doggett", {"n_elements": 2, "m_chordwise": 2})
    vs = S.parse_variables(rd, ["beams.0.stiffness.EA"])
    assert S.frequency_sensitivity(rd, 12, vs).value > 0
    with pytest.raises(CaseError, match="--of.*N <= 12"):
        S.frequency_sensitivity(rd, 13, vs)


# free-flight onsets about the trim (coarse SFW: 10 elements a wing, 4 chordwise panels,
# 8 modes, wake 5 chords; the BFF onset near 40.5 m/s)
FREE = {"rho": 1.225, "n_modes": 8, "wake_chords": 5.0}
FREE_SPEEDS = np.array([38.0, 42.0])


@pytest.mark.slow
def test_bff_onset_derivative_matches_fresh_free_flight_analyses(sfw):
    """dV_BFF/dp (Eq. B: eigenvectors of A about the trim, dA by the default method "exact")
    against central differences of fresh free_flight_stability runs of the changed case,
    their onsets bisected to 1e-7 m/s (1e-5 of the onset's change at this step; the step
    study of docs/sensitivity.md: 1.6e-6 at h = 1e-3)."""
    from flexwing.analysis.free_flight import free_flight_stability

    path = "lumped_masses.*.mass"
    r = S.free_onset_sensitivity(sfw, S.parse_variables(sfw, [path]), FREE_SPEEDS, **FREE)
    assert abs(r.extra["re_s_at_onset"]) < 1e-6  # the bisected onset is on Re s = 0
    assert "1sfb" in r.extra["mechanism"]

    def onset(d):
        res = free_flight_stability(S.apply_design(sfw, d), FREE_SPEEDS, tol_ms=1e-7, **FREE)
        return S.free_onsets(res)[0].speed_ms

    assert_close(r.gradient[path], central(onset, path, 80.0, 1e-3), 0.0, path)


def test_free_flight_onset_bad_input_refused_before_any_work(sfw):
    from click.testing import CliRunner

    from flexwing.errors import CaseError

    vs = S.parse_variables(sfw, ["lumped_masses.*.mass"])
    with pytest.raises(CaseError, match="--of.*onset:N with N >= 1"):
        S.free_onset_sensitivity(sfw, vs, FREE_SPEEDS, "onset:0", **FREE)
    rd = get_case("ricketts-doggett", SMALL)
    with pytest.raises(CaseError, match="free-flying case"):
        S.free_onset_sensitivity(rd, S.parse_variables(rd, PATHS[:1]), FREE_SPEEDS, **FREE)
    args = ["sensitivity", "sfw", "--set", "n_elements=10", "--of", "bff_speed", "--wrt",
            "mass_span_fraction"]  # fmt: skip
    bad = CliRunner().invoke(main, args)
    assert bad.exit_code == 2 and "--speeds" in bad.output
    bad = CliRunner().invoke(main, args[:5] + ["onset:x", *args[6:], "--speeds", "30:50:5"])
    assert bad.exit_code == 2 and "onset:N" in bad.output


def test_a_group_of_lumped_masses_is_one_variable(sfw):
    """lumped_masses.0,1.<x>: the pair together (the SFW's two wings: the same as '*'); an
    index twice in a group is refused."""
    from flexwing.errors import CaseError

    vs = S.parse_variables(sfw, ["lumped_masses.0,1.mass", "lumped_masses.0,1.span_fraction"])
    assert [v.masses for v in vs] == [(0, 1), (0, 1)] and vs[0].value == 80.0
    g = S.frequency_sensitivity(sfw, 2, vs).gradient
    ref = S.frequency_sensitivity(
        sfw, 2, S.parse_variables(sfw, ["lumped_masses.*.mass", "mass_span_fraction"])
    ).gradient
    assert g["lumped_masses.0,1.mass"] == ref["lumped_masses.*.mass"]
    assert g["lumped_masses.0,1.span_fraction"] == ref["mass_span_fraction"]
    with pytest.raises(CaseError, match="lumped_masses.0,0.mass"):
        S.parse_variables(sfw, ["lumped_masses.0,0.mass"])


def test_centre_of_mass_offset_derivatives_match_central_differences():
    """beams.<b>.cg.<axis>: frequency and flutter onset about a wing with its centre of mass
    moved off the elastic axis (about xi = 0 the derivative is 0 by symmetry: no check)."""
    rd0 = get_case("ricketts-doggett", SMALL)
    wing = S.apply_design(rd0, {"beams.0.cg.y": 0.02, "beams.0.cg.z": 0.01})
    paths = ["beams.0.cg.y", "beams.0.cg.z[2]"]
    vs = S.parse_variables(wing, paths)
    assert [v.value for v in vs] == pytest.approx([0.02, 0.01]) and vs[0].unit == "m"
    r = S.frequency_sensitivity(wing, 3, vs)
    fl = S.flutter_sensitivity(wing, vs, np.arange(30.0, 101.0, 10.0), rho=1.0, wake_chords=5)
    model = S.flutter_model(wing, None, 5)
    start = S.solve_onset(model, 1.0, fl.value, 2j * np.pi * fl.extra["frequency_hz"])

    def onset(d):
        m = S.flutter_model(S.apply_design(wing, d), None, 5)
        return S.solve_onset(m, 1.0, start.speed_ms, start.point.lam, start.point.v).speed_ms

    h = 1e-4  # m: truncation (h^2) and round-off both below 1e-5 relative (docs step study)
    for v in vs:

        def freq(d):
            return S.frequency_sensitivity(S.apply_design(wing, d), 3, vs[:1]).value

        fd = (freq({v.path: v.value + h}) - freq({v.path: v.value - h})) / (2 * h)
        assert_close(r.gradient[v.path], fd, 0.0, v.path)
        fd = (onset({v.path: v.value + h}) - onset({v.path: v.value - h})) / (2 * h)
        assert_close(fl.gradient[v.path], fd, 0.0, v.path)


def test_the_fastest_slow_root_skips_the_neutral_and_the_fast_roots():
    """g_slow's root (free_damping): the largest Re s below SLOW_ROOT_HZ, the neutral roots
    (|s| < 1e-3) and a fast aerodynamic lag root (3 Hz, Re s = 5 /s) left out. Synthetic
    diagonal A = exp(s dt): the spiral (0.4 /s) and a slow pair at 0.7 /s, 0.2 Hz."""
    dt = 1e-3
    slow = complex(0.7, 2 * np.pi * 0.2)
    s = np.array([0.0, complex(5.0, 2 * np.pi * 3.0), 0.4, slow, slow.conjugate()], complex)
    root = S.fastest_slow_root_of(np.diag(np.exp(s * dt)), dt)
    assert root.real == pytest.approx(0.7, abs=1e-9)  # log(exp(s dt)) / dt: round-off only
    assert abs(root.imag) == pytest.approx(2 * np.pi * 0.2, abs=1e-9)
    fast_only = np.diag(np.exp(np.array([0.0, complex(5.0, 2 * np.pi * 3.0)]) * dt))
    assert S.fastest_slow_root_of(fast_only, dt) == complex(-np.inf)


def test_onset_derivative_after_two_branches_cross_in_frequency():
    """R&D -15 deg: the 2nd-bending branch falls through the 1st torsion-bending one in
    frequency near 92 m/s (the branch that goes unstable at 97.84 m/s, 38.8 Hz, has crossed
    another in frequency on the way); its onset derivative against central differences of
    rebuilt models at h = 1e-4 (the step study in docs/sensitivity.md: 1e-3 shows the curvature
    near the crossing, up to 5e-4)."""
    from flexwing.analysis.flutter import flutter_analysis

    wing = get_case("ricketts-doggett", {**SMALL, "sweep_deg": -15.0})
    model = S.flutter_model(wing, None, 5)
    res = flutter_analysis(wing, np.arange(85.0, 101.0, 5.0), 1.0, None, 5, model=model)
    f = res.eigenvalues.imag / (2 * np.pi)
    assert np.any(np.diff(np.sign(f[:, 1] - f[:, 2])) != 0)  # the two branches cross
    inst = [i for i in res.instabilities if i.kind == "flutter" and (i.speed_ms or 0) > 95][0]
    on = S.solve_onset(model, 1.0, inst.speed_ms, 2j * np.pi * inst.frequency_hz)
    assert on.speed_ms == pytest.approx(97.843, abs=0.01)
    vs = S.parse_variables(wing, [PATHS[0], PATHS[1], PATHS[3]])
    g = S.onset_gradient(model, wing, on, vs)

    def onset(d):
        m = S.flutter_model(S.apply_design(wing, d), None, 5)
        return S.solve_onset(m, 1.0, on.speed_ms, on.point.lam, on.point.v).speed_ms

    for v, gv in zip(vs, g, strict=True):
        assert_close(gv, central(onset, v.path, 1.0, 1e-4), 0.0, v.path)


EA = "beams.0.elastic_axis"


def test_elastic_axis_derivatives_match_fresh_analyses():
    """The elastic axis (chord fraction; lattice and physical mass fixed) at 0.45 chord on the
    R&D 0 deg wing: frequency, divergence, tip displacement and flutter onset against central
    differences of fresh analyses at h = 1e-4 chord (the step study of docs/sensitivity.md:
    truncation 1e-2 relative at h = 1e-2, h^2 below; the gradient is exact,
    analysis/sensitivity_geometry.py)."""
    from flexwing.aero.lattice import aircraft_grids

    base = get_case("ricketts-doggett", SMALL)
    wing = S.apply_design(base, {EA: 0.45})
    (v,) = S.parse_variables(wing, [EA])
    assert (v.value, v.unit) == (pytest.approx(0.45), "chord fraction")
    for a, b in zip(aircraft_grids(base), aircraft_grids(wing), strict=True):
        assert np.allclose(a.zeta_A, b.zeta_A, rtol=0, atol=1e-15)  # the lattice stays

    def first_moment(ac):  # sum m L (mid-point + C_AB xi): the physical mass stays
        st = ac.structure
        mid = 0.5 * (st.node_pos_A[st.elements[:, 0]] + st.node_pos_A[st.elements[:, 1]])
        m, xi = st.mass[:, 0, 0], np.array([S._mass_parts(M)[1] for M in st.mass])
        cg_A = mid + np.einsum("eij,ej->ei", st.frame_B, xi)
        return np.einsum("e,ei->i", m * st.element_length, cg_A)

    assert np.allclose(first_moment(wing), first_moment(base), rtol=0, atol=1e-14)
    speeds = np.arange(40.0, 101.0, 10.0)
    kw = {"frequency:2": {}, "divergence_q": {}, "tip_displacement": {"speed_ms": 30.0},
          "flutter_speed": {"speeds_ms": speeds, "wake_chords": 5.0}}  # fmt: skip
    for of, opts in kw.items():
        r = S.sensitivity(wing, of, [EA], **opts)

        def f(x, of=of, opts=opts):
            return S.sensitivity(S.apply_design(wing, {EA: x}), of, [PATHS[0]], **opts).value

        h = 1e-4
        assert_close(r.gradient[EA], (f(0.45 + h) - f(0.45 - h)) / (2 * h), 0.0, of)
        assert r.to_dict()["gradient_units"][EA] == f"{r.unit} per chord fraction"


def test_elastic_axis_outside_the_chord_is_refused():
    base = get_case("ricketts-doggett", SMALL)
    with pytest.raises(S.CaseError) as e:
        S.apply_design(base, {EA: 1.2})
    assert EA in str(e.value) and "1.2" in str(e.value) and "\n" not in str(e.value)
    edge = S.apply_design(base, {EA: 0.9995})  # inside the chord, but not by the step
    with pytest.raises(S.CaseError, match="elastic_axis"):
        S.parse_variables(edge, [EA])


def test_elastic_axis_on_a_tapered_wing(tmp_path):
    """A taper turns the moved beam line (the section frames turn with it, e1 along each
    element): the lattice stays and dq_D/dx matches fresh analyses (h = 1e-4; 4.8e-7 measured)."""
    from pathlib import Path

    from flexwing.aero.lattice import aircraft_grids

    text = (Path(__file__).parents[2] / "examples" / "ricketts_doggett.toml").read_text()
    edits = [
        ("n_elements = 20", "n_elements = 6"),
        ("m_chordwise = 8", "m_chordwise = 4"),
        ("chord_root = 0.127", "chord_root = 0.127\nchord_tip = 0.07\n#"),
        ("elastic_axis = 0.5", "elastic_axis = 0.4\nelastic_axis_tip = 0.45\n#"),
    ]
    for old, new in edits:
        assert old in text
        text = text.replace(old, new)
    (tmp_path / "taper.toml").write_text(text)
    wing = get_case(str(tmp_path / "taper.toml"))
    moved = S.apply_design(wing, {EA: 0.475})
    for a, b in zip(aircraft_grids(wing), aircraft_grids(moved), strict=True):
        assert np.allclose(a.zeta_A, b.zeta_A, rtol=0, atol=1e-15)
    r = S.sensitivity(wing, "divergence_q", [EA])
    x, h = r.variables[EA][0], 1e-4
    fd = [S.divergence_q(S.apply_design(wing, {EA: x + s * h}))[0] for s in (1, -1)]
    assert_close(r.gradient[EA], (fd[0] - fd[1]) / (2 * h), 0.0, "tapered divergence_q")


GJ, CG = "beams.0.stiffness.GJ", "beams.0.cg.y"


@pytest.fixture(scope="module")
def crossing():
    """The 0 deg R&D wing (bending and torsion uncoupled: centre of mass on the axis) with GJ
    scaled so that the 1st torsion (55.10 Hz at the case, omega^2 linear in the scale) falls
    exactly onto the 2nd bending (48.385 Hz): frequency:2 and :3 are one repeated root."""
    rd = get_case("ricketts-doggett", SMALL)
    f2, f3 = (S.frequency_sensitivity(rd, m, []).value for m in (2, 3))
    return rd, S.apply_design(rd, {GJ: (f2 / f3) ** 2})


def _sorted(case, d: dict, mode: int) -> float:
    return S.frequency_sensitivity(S.apply_design(case, d), mode, []).value


def _one_sided(f, x0: float, h: float) -> float:
    """Second-order one-sided difference (-3 f(x0) + 4 f(x0 + h) - f(x0 + 2 h)) / (2 h)."""
    return (-3 * f(x0) + 4 * f(x0 + h) - f(x0 + 2 * h)) / (2 * h)


def test_sorted_frequencies_at_an_exact_crossing_are_one_sided(crossing):
    """At the crossing the sorted frequencies have a kink: their derivatives for an increasing
    variable are the ascending eigenvalues of the pair's projected dK - omega^2 dM (GJ: 0 for
    the lower place, the torsion rate f / 2 for the upper; the coupling cg.y splits the pair
    linearly, -c and +c), as forward differences show; backward differences give the other
    place's and central ones the mean (docs step study: forward 2.6e-9 at h = 1e-4)."""
    _, c = crossing
    vs = S.parse_variables(c, [GJ, CG])
    low, high = (S.frequency_sensitivity(c, m, vs) for m in (2, 3))
    assert low.extra["repeated"] == 2 and "repeated root" in low.notes[0]
    f = low.value
    assert low.gradient[GJ] == pytest.approx(0.0, abs=1e-10 * f)  # bending: GJ does not enter
    assert high.gradient[GJ] == pytest.approx(f / 2, rel=1e-9)  # torsion: omega^2 ~ GJ
    assert low.gradient[CG] == pytest.approx(-high.gradient[CG], rel=1e-6)
    h = {GJ: 1e-4, CG: 1e-5}  # scale factor; m on a 0.127 m chord
    x0 = {GJ: 1.0, CG: 0.0}
    for p in (GJ, CG):
        for r, m in ((low, 2), (high, 3)):

            def place(x, p=p, m=m):
                return _sorted(c, {p: x}, m)

            other = (high if m == 2 else low).gradient[p]
            assert_close(r.gradient[p], _one_sided(place, x0[p], h[p]), f / 2, (p, m))
            # from the left the sorted place follows the other branch
            assert_close(other, _one_sided(place, x0[p], -h[p]), f / 2, (p, m, "backward"))


def test_a_branch_followed_by_its_shape_through_the_crossing(crossing):
    """branch_frequency_sensitivity: the torsion and the bending branch, picked by MAC against
    the case's own mode shapes, keep their rates through the crossing (the pair's eigenvectors
    of each variable's projected derivative), so central differences of the MAC-tracked
    frequency straddling the kink agree (1.1e-9 at h = 1e-4, docs step study); 1e-3 below the
    crossing the sorted frequency:2 (torsion there) agrees only for steps that do not reach
    it (h = 1e-4), the tracked one for every step."""
    rd, c = crossing
    refs = {"torsion": S.mode_shape(rd, 3), "bending": S.mode_shape(rd, 2)}
    paths = [GJ, "beams.0.stiffness.EI2", "beams.0.inertia"]
    vs = S.parse_variables(c, paths)

    def tracked(case, ref):
        return lambda d: S.branch_frequency_sensitivity(S.apply_design(case, d), ref, []).value

    for name, ref in refs.items():
        r = S.branch_frequency_sensitivity(c, ref, vs)
        assert r.extra["repeated"] == 2 and r.extra["mac"] > 0.8, (name, r.extra)
        for p in paths:
            assert_close(r.gradient[p], central(tracked(c, ref), p, 1.0, 1e-4), r.value / 2, p)
    f_cross = r.value
    g = S.branch_frequency_sensitivity(c, refs["torsion"], vs).gradient[GJ]
    assert g == pytest.approx(f_cross / 2, rel=1e-9)  # omega^2 linear in the GJ scale
    s_cross = (f_cross / S.frequency_sensitivity(rd, 3, []).value) ** 2
    below = S.apply_design(rd, {GJ: s_cross * (1 - 1e-3)})
    exact = S.frequency_sensitivity(below, 2, vs[:1]).gradient[GJ]
    follow = S.branch_frequency_sensitivity(below, refs["torsion"], vs[:1])
    assert follow.gradient[GJ] == pytest.approx(exact, rel=1e-9)
    sorted_fd = {h: central(lambda d: _sorted(below, d, 2), GJ, 1.0, h) for h in (1e-4, 1e-2)}
    assert_close(exact, sorted_fd[1e-4], 0.0, "sorted, h below the distance to the crossing")
    assert abs(sorted_fd[1e-2] / exact - 1) > 0.1  # straddles the kink
    fd = central(tracked(below, refs["torsion"]), GJ, 1.0, 1e-2)
    assert abs(fd / exact - 1) < 2e-5  # tracked: only the h^2 truncation (1.2e-5 at 1e-2)


def test_veering_frequencies_match_central_differences():
    """A centre-of-mass offset cg.y = 0.2 mm couples bending and torsion: the two branches
    veer (0.072 Hz apart at 48.35 Hz, GJ scale 0.771133) instead of crossing; the sorted
    frequencies are smooth there, with curvature ~ 1 / gap, so central differences agree once
    h is below the gap. Before the shapes' Rayleigh-Ritz (``_elastic_modes``) the derivative
    was 8e-6 off at every h <= 1e-4 (the solver's mixing of the close pair); now 5e-9 at
    h = 1e-5 (docs table)."""
    rd = get_case("ricketts-doggett", SMALL)
    wing = S.apply_design(S.apply_design(rd, {CG: 2e-4}), {GJ: 0.7711330166787237})
    vs = S.parse_variables(wing, [GJ])
    for m in (2, 3):
        r = S.frequency_sensitivity(wing, m, vs)
        assert r.extra["repeated"] == 1
        fd = central(lambda d, m=m: _sorted(wing, d, m), GJ, 1.0, 1e-5)
        # h^2 truncation ~ (h / gap)^2 ~ 1e-8 and round-off ~1e-8 / h: 1e-6 is 20 x both
        assert abs(fd / r.gradient[GJ] - 1) < 1e-6, (m, fd, r.gradient[GJ])


def test_a_reference_shape_without_mass_is_refused(crossing):
    """A zero reference shape has no MAC with any mode: refused by name, not mode 1 picked with
    a NaN MAC (review finding)."""
    rd, c = crossing
    ref = np.zeros_like(S.mode_shape(rd, 2))
    with pytest.raises(CaseError, match="reference"):
        S.branch_frequency_sensitivity(c, ref, [])


@pytest.mark.parametrize("n_modes", [6, 12])
def test_modal_onset_derivative_includes_the_modes_change(n_modes):
    """With --n-modes the onset's derivative is that of the modal model rebuilt at p +- h (its
    modes polished to round-off: the eigensolver's shapes carry ~1e-8 noise that a difference
    over h divides by h), not of the design point's frozen modes."""
    rd0 = get_case("ricketts-doggett", SMALL)
    paths = ["beams.0.stiffness.GJ", "beams.0.stiffness.EI2[*]", "beams.0.mass_per_length[5]"]
    vs = S.parse_variables(rd0, paths)
    speeds = np.arange(40.0, 101.0, 10.0)
    r = S.flutter_sensitivity(rd0, vs, speeds, 1.0, n_modes, 5.0)
    frozen = S.flutter_sensitivity(rd0, vs, speeds, 1.0, n_modes, 5.0, modes="frozen")
    assert "change included" in r.notes[0] and "frozen" in frozen.notes[0]
    start = S.solve_onset(S.flutter_model(rd0, n_modes, 5.0), 1.0, r.value,
                          2j * np.pi * r.extra["frequency_hz"])  # fmt: skip

    def onset(d):
        m = S.polished_modal_model(S.apply_design(rd0, d), n_modes, 5.0)
        return S.solve_onset(m, 1.0, start.speed_ms, start.point.lam, start.point.v).speed_ms

    worst_frozen = 0.0
    for v in vs:
        fd = central(onset, v.path, v.value, 1e-4)
        # the step study (docs/sensitivity.md): <= 1e-6 relative at h = 1e-4 (h^2 truncation
        # and the onset's round-off / h); 1e-5 leaves a margin, the frozen modes are off by
        # up to 8.6e-2 (6 modes) and 2.9e-3 (12 modes) on these entries
        assert abs(r.gradient[v.path] - fd) <= 1e-5 * abs(fd), (v.path, r.gradient[v.path], fd)
        worst_frozen = max(worst_frozen, abs(frozen.gradient[v.path] - fd) / abs(fd))
    assert worst_frozen > 1e-3  # the check tells the two apart


def test_modal_onset_with_a_repeated_retained_root(crossing):
    """At the exact crossing (frequency:2 = :3) the retained span of 3 modes is smooth (Eq. N is
    indifferent to the mixing of repeated retained roots): the derivative matches the
    rebuilt modal model (1.5e-6 at h = 1e-4 in the step study; the frozen modes 3-18 % off);
    2 modes split the repeated root, refused before any analysis."""
    _, c = crossing
    vs = S.parse_variables(c, ["beams.0.stiffness.EI2[1]", "beams.0.stiffness.EI2[5]"])
    speeds = np.arange(20.0, 121.0, 10.0)
    with pytest.raises(CaseError, match="repeated root"):
        S.flutter_sensitivity(c, vs, speeds, 1.0, 2, 5.0)
    r = S.flutter_sensitivity(c, vs, speeds, 1.0, 3, 5.0)
    start = S.solve_onset(S.flutter_model(c, 3, 5.0), 1.0, r.value,
                          2j * np.pi * r.extra["frequency_hz"])  # fmt: skip

    def onset(d):
        m = S.polished_modal_model(S.apply_design(c, d), 3, 5.0)
        return S.solve_onset(m, 1.0, start.speed_ms, start.point.lam, start.point.v).speed_ms

    for v in vs:
        fd = central(onset, v.path, v.value, 1e-4)
        assert abs(r.gradient[v.path] - fd) <= 1e-5 * abs(fd), (v.path, r.gradient[v.path], fd)


def test_cli_modes_choice_and_its_note():
    """--modes exact (the default) and frozen reach the modal onset; the note says which."""
    from click.testing import CliRunner

    args = ["sensitivity", "ricketts-doggett", "--set", "n_elements=6", "--set", "m_chordwise=4",
            "--of", "flutter_speed", "--speeds", "40:100:10", "--rho", "1.0",
            "--wake-chords", "5", "--n-modes", "6",
            "--wrt", "beams.0.stiffness.EI2[1]", "--json"]  # fmt: skip
    notes = {}
    for modes in ("exact", "frozen"):
        r = CliRunner().invoke(main, [*args, "--modes", modes])
        assert r.exit_code == 0, r.output
        notes[modes] = json.loads(r.output)["notes"][0]
    assert "change included" in notes["exact"] and "frozen" in notes["frozen"]
    bad = CliRunner().invoke(main, [*args, "--modes", "rebuilt"])
    assert bad.exit_code == 2 and "--modes" in bad.output
