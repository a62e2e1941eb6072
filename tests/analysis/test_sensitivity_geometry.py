"""The exact elastic-axis derivatives (analysis/sensitivity_geometry.py) against central
differences of the assembled model and of fresh analyses, on small meshes (docs/sensitivity.md).

The assembled matrices are smooth in the axis position x (the frames turn with a taper: not
polynomial), so a central difference at h = 1e-4 chord carries h^2 truncation ~1e-8 relative
and round-off ~1e-16 / h relative to the largest entry: 1e-6 of the largest entry bounds both.
"""

import numpy as np
import pytest

from flexwing.analysis import sensitivity as S
from flexwing.analysis import sensitivity_geometry as G
from flexwing.analysis.divergence import aero_stiffness
from flexwing.cases import get_case
from flexwing.linear.assemble import coupled_model
from flexwing.structure.assembly import free_dofs, mass_matrix, reference_state, tangent_stiffness

EA = "beams.0.elastic_axis"
H = 1e-4  # chord fraction
MATRIX_RTOL = 1e-6  # of the largest entry: h^2 truncation and round-off / h, see above
RTOL = 1e-4  # fresh analyses (the bar; docs/sensitivity.md step study)


def _K_M(ac):
    st = ac.structure
    return tangent_stiffness(st, reference_state(st)).toarray(), mass_matrix(st).toarray()


def _close(exact, fd, base, what):
    """Within MATRIX_RTOL of the derivative's largest entry, or of the round-off of the
    difference (~1e-16 / h of the matrix's largest entry: a derivative that is ~0)."""
    tol = MATRIX_RTOL * np.abs(fd).max() + 1e-10 * np.abs(base).max()
    assert np.abs(exact - fd).max() <= tol, what


def test_exact_model_derivatives_match_central_differences_of_the_assembled_model():
    """On the -15 deg R&D wing with its axis at 0.55 chord: dK, dM, dK_a and the coupled
    model's dH(z) at a flutter-like z against central differences of the rebuilt model."""
    base = get_case("ricketts-doggett", {"n_elements": 4, "m_chordwise": 3, "sweep_deg": -15})
    wing = S.apply_design(base, {EA: 0.55})
    (v,) = S.parse_variables(wing, [EA])
    plus, minus = (S.apply_design(wing, {EA: 0.55 + s * H}) for s in (1, -1))
    dK, dM = S.matrix_derivatives(wing, v)
    (Kp, Mp), (Km, Mm) = _K_M(plus), _K_M(minus)
    _close(dK.toarray(), (Kp - Km) / (2 * H), Kp, "dK")
    _close(dM.toarray(), (Mp - Mm) / (2 * H), Mp, "dM")
    free = free_dofs(wing.structure)
    K_a = aero_stiffness(wing)
    dKa = S._aero_stiffness_rate(wing, v, K_a, free)[0]
    # K_a is itself a forward difference (step 1e-6) of the VLM loads: its truncation ~1e-6 and
    # round-off ~1e-10 relative, over 2 H, bound the check at ~1e-5 of its largest entry
    Ka_p = aero_stiffness(plus)
    fd = (Ka_p - aero_stiffness(minus)) / (2 * H)
    assert np.abs(dKa - fd).max() <= 1e-5 * np.abs(Ka_p).max()
    assert np.abs(dKa - fd).max() <= 1e-3 * np.abs(fd).max()
    model = coupled_model(wing, None, 3.0)
    z = np.exp(0.3j)  # a root near the flutter frequency
    dH = G.generalised_transfer_rate(model, wing, G.node_shift_rate(wing, v.beams), z, 3.0)
    Hp, Hm = (coupled_model(x, None, 3.0, basis=model.beam).aero_transfer(z) for x in (plus, minus))
    _close(dH, (Hp - Hm) / (2 * H), Hp, "dH")


def test_exact_axis_derivatives_match_fresh_analyses_on_a_tapered_wing():
    """A taper turns the moved line (frames, lengths): divergence_q and the frequencies of the
    R&D wing with its chord tapered 0.127 -> 0.07 m and its axis 0.4 -> 0.45 chord, moved 0.03
    chord off the centre of mass (on it the frequencies are stationary), against central
    differences of fresh analyses (h = 1e-4 chord)."""
    import dataclasses

    wing = get_case("ricketts-doggett", {"n_elements": 5, "m_chordwise": 3})
    (surf,) = wing.surfaces
    taper = dataclasses.replace(surf, chord=np.linspace(0.127, 0.07, len(surf.chord)),
                                elastic_axis=np.linspace(0.4, 0.45, len(surf.chord)))  # fmt: skip
    wing = dataclasses.replace(wing, surfaces=(taper,))
    wing = S.apply_design(wing, {EA: S.parse_variables(wing, [EA])[0].value + 0.03})
    for of in ("frequency:2", "frequency:3", "divergence_q"):
        r = S.sensitivity(wing, of, [EA])
        x = r.variables[EA][0]
        f = [S.sensitivity(S.apply_design(wing, {EA: x + s * H}), of, ["beams.0.inertia"]).value
             for s in (1, -1)]  # fmt: skip
        fd = (f[0] - f[1]) / (2 * H)
        assert abs(fd - r.gradient[EA]) <= RTOL * abs(r.gradient[EA]), (of, r.gradient[EA], fd)


@pytest.fixture(scope="module")
def sfw():
    return get_case("sfw", {"n_elements": 10, "m_chordwise": 3})


def test_shared_root_node_stays_and_the_moved_case_is_the_case_at_zero(sfw):
    """The SFW's wings share their root node: it stays (and so does the other wing); the wing's
    own nodes move by dx c along the chord; moving by 0 gives the case itself (the along-beam
    centre-of-mass offset of the swept sections kept, not zeroed)."""
    (v,) = S.parse_variables(sfw, [EA])
    st = sfw.structure
    moved = S.apply_design(sfw, {EA: v.value + 0.01}).structure
    shift = moved.node_pos_A - st.node_pos_A
    root = int(np.asarray(st.beam_nodes["right_wing"])[0])
    assert root in G.shared_nodes(sfw, (0,))
    assert np.all(shift[root] == 0) and np.all(shift[np.asarray(st.beam_nodes["left_wing"])] == 0)
    own = np.asarray(st.beam_nodes["right_wing"])[1:]
    chord = np.asarray(sfw.surfaces[0].chord)[1:]
    assert np.allclose(shift[own], 0.01 * chord[:, None] * [1.0, 0.0, 0.0], rtol=0, atol=1e-14)
    same = S.apply_design(sfw, {EA: v.value}).structure
    assert np.allclose(same.mass, st.mass, rtol=0, atol=1e-14)
    assert np.allclose(same.frame_B, st.frame_B, rtol=0, atol=1e-14)


def test_shared_node_axis_derivatives_match_fresh_analyses(sfw):
    """frequency:2 of the free SFW with respect to one wing's axis and both wings' together,
    and the assembled dK, dM, against central differences (h = 1e-3 chord: the free structure's
    eigen-solution noise ~1e-7 relative needs the larger step; truncation ~1e-6 there)."""
    h = 1e-3
    for path in (EA, "beams.*.elastic_axis"):
        (v,) = S.parse_variables(sfw, [path])
        plus, minus = (S.apply_design(sfw, {path: v.value + s * h}) for s in (1, -1))
        dK, dM = S.matrix_derivatives(sfw, v)
        (Kp, Mp), (Km, Mm) = _K_M(plus), _K_M(minus)
        K_big = np.abs(Kp).max()  # the axial terms: the truncation of the turned root elements
        assert np.abs(dK.toarray() - (Kp - Km) / (2 * h)).max() <= 1e-4 * K_big, path
        _close(dM.toarray(), (Mp - Mm) / (2 * h), Mp, path)
        r = S.sensitivity(sfw, "frequency:2", [path])
        fd = (S.sensitivity(plus, "frequency:2", [EA]).value
              - S.sensitivity(minus, "frequency:2", [EA]).value) / (2 * h)  # fmt: skip
        assert abs(fd - r.gradient[path]) <= RTOL * abs(r.gradient[path]), (path, r.gradient, fd)


def test_lifting_reference_transfer_rate_and_cambered_refusal():
    """A cambered wing lifts at zero incidence: the coupled model's dH(z) (with the arms'
    turning under the reference loads) against central differences of the rebuilt model; its
    divergence_q elastic-axis derivative is refused on one line (not verified there)."""
    import dataclasses

    base = get_case("ricketts-doggett", {"n_elements": 4, "m_chordwise": 3, "sweep_deg": -15})
    (surf,) = base.surfaces
    base = dataclasses.replace(base, surfaces=(dataclasses.replace(surf, camber=(0.04, 0.4)),))
    wing = S.apply_design(base, {EA: 0.55})
    (v,) = S.parse_variables(wing, [EA])
    model = coupled_model(wing, None, 3.0)
    assert model.uvlm.loaded
    z = np.exp(0.3j)
    dH = G.generalised_transfer_rate(model, wing, G.node_shift_rate(wing, v.beams), z, 3.0)
    Hp, Hm = (
        coupled_model(S.apply_design(wing, {EA: 0.55 + s * H}), None, 3.0, basis=model.beam)
        .aero_transfer(z) for s in (1, -1)
    )  # fmt: skip
    _close(dH, (Hp - Hm) / (2 * H), Hp, "dH, lifting reference")
    with pytest.raises(S.CaseError, match="uncambered") as e:
        S.sensitivity(wing, "divergence_q", [EA])
    assert "\n" not in str(e.value)
