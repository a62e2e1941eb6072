"""The Swept Flying Wing (Simpson & Palacios 2015, section IV; docs/references.md A2).

Given by the paper (Table 4): two symmetric beams whose chord, mass m, torsional inertia I1, EA,
GJ, EI2 (flapwise) and EI3 (in-plane) vary linearly from root to tip; two 40 kg lumped masses
with 5 kg m2 pitch inertia at a span fraction (10 %, 20 %, 30 %), 0.1 m aft of the elastic axis.

Not given; reconstructed from the rigid-body properties of Table 5 (docs/sfw-reconstruction.md
has the arithmetic and the study of the readings):
- semi-span 4.0 m: I_roll changes by 80 kg (y2^2 - y1^2) between the mass cases, which fixes the
  masses at y = fraction x 4.0 m and reproduces all three I_roll values;
- beam sweep 21.4 deg: the CoG moves aft 7.1 % of the root chord per 10 % of span, which fixes
  the line along which the masses move; the beam length 4.0 / cos(21.4 deg) = 4.30 m is the one
  the distributed mass requires (73.1 kg = 2 x 8.5 kg/m x L);
- section inertia J = diag(I1, I1/2, I1/2) about the section centre of mass: Table 5 has
  I_yaw - I_roll - I_pitch = -12.6 kg m2 in every case = -(two lumped pitch inertias + the
  integral of I1); for a planar body the deficit is the integral of J1 + J2 - J3, so J2 = J3,
  and a cross-section (no extent along the beam) has J1 = J2 + J3 (perpendicular axes), so
  J2 = J3 = I1 / 2 (``section_inertia_ratio`` a = 0.5);
- beam root 0.3805 m aft of the nose apex and the section centre of mass (-0.2336 + 0.3150 c) m
  aft of the beam along the streamwise chord x (c the local chord): the fit of the CoG and
  I_pitch of the three cases (scripts/sfw_reconstruction.py, on 160 elements per wing);
  m_total, I_roll and I_yaw are then independent checks: -0.04 %, within 0.07 % and 0.06 % in
  all three cases (with the centre of mass along e2 instead, I_roll and I_yaw miss by 1.4 %);
  the frequencies of Table 5 are not used;
- readings of the text: the lumped masses 0.1 m aft along x (the paper updates their "chordwise
  offset" as they move, to stay 0.1 m from the beam), their 5 kg m2 about the aircraft pitch
  axis, the section centre of mass on the streamwise chord like the aerofoil sections
  (``section_cg_axis`` and the two ``lumped_*_axis`` parameters give the alternatives the
  study compares);
- planform: the beam on a constant fraction of the local chord (``ea_chord_fraction``, default the
  root value 0.3805/1.15 = 0.331), which makes the leading-edge sweep 23.4 deg (the published
  model's 20 deg with an elastic axis at 25 % chord contradicts the mass data with the masses
  0.1 m aft of the beam);
- shear stiffness GA2 = GA3 = 1e9 N (shear-rigid).
Control surfaces: per wing one inboard (15-35 % span) and three outboard (45-65, 65-85,
85-100 %), hinge at 80 % chord: 2 inboard and 6 outboard in all, as the paper names them.
"""

from __future__ import annotations

import numpy as np

from flexwing.errors import CaseError
from flexwing.model.parts import (
    Aircraft,
    Beam,
    ControlSurface,
    LiftingSurface,
    LumpedMass,
    build_structure,
    element_frames,
    sectional_mass,
    sectional_stiffness,
)

ROOT = {"chord": 1.15, "m": 15.0, "I1": 0.5, "EA": 1.0e7, "GJ": 7.5e4, "EI2": 4.5e4, "EI3": 2.4e6}
TIP = {"chord": 0.65, "m": 2.0, "I1": 0.1, "EA": 1.0e7, "GJ": 3.0e4, "EI2": 2.0e4, "EI3": 1.0e6}
# Table 5 of the paper: m_total (kg), CoG (% root chord aft of the nose apex), I_roll, I_pitch,
# I_yaw (kg m2, about the CoG), and the eight elastic frequencies (Hz, ascending, named as
# TABLE5_MODE_NAMES), per lumped-mass span fraction
TABLE5_RIGID = {
    0.1: (153.1, 71.90, 255.4, 28.18, 271.0),
    0.2: (153.1, 79.02, 293.8, 24.35, 305.6),
    0.3: (153.1, 86.17, 357.8, 22.42, 367.6),
}
TABLE5_MODE_NAMES = (
    "1sfb",
    "1asfb",
    "2sfb",
    "2asfb/1asT",
    "1sllb",
    "3asfb/2asT",
    "1sT",
    "3asT/3asfb",
)
TABLE5_FREQ_HZ = {
    0.1: (5.15, 8.31, 15.8, 20.3, 22.2, 23.7, 34.2, 35.4),
    0.2: (5.00, 7.05, 16.8, 17.3, 21.7, 22.9, 35.7, 37.7),
    0.3: (5.02, 6.77, 13.9, 16.9, 23.4, 24.9, 30.3, 41.1),
}
LUMPED_MASS_KG = 40.0
LUMPED_PITCH_INERTIA = 5.0
LUMPED_OFFSET_AFT = 0.1


def _wing_beam(
    name: str,
    side: float,
    n_elements: int,
    sweep: float,
    semi_span: float,
    root_x: float,
    cg_const: float,
    cg_chord: float,
    shear: float,
    inertia_ratio: float,
    cg_axis: str,
) -> Beam:
    tip = np.array([root_x + semi_span * np.tan(sweep), side * semi_span, 0.0])
    root = np.array([root_x, 0.0, 0.0])
    s = np.linspace(0.0, 1.0, n_elements + 1)
    pos = root[None] * (1 - s[:, None]) + tip[None] * s[:, None]
    eta = 0.5 * (s[1:] + s[:-1])
    frames = element_frames(pos, (1.0, 0.0, 0.0))

    def lin(key: str) -> np.ndarray:
        return ROOT[key] + (TIP[key] - ROOT[key]) * eta

    chord, m, I1 = lin("chord"), lin("m"), lin("I1")
    K = np.stack(
        [
            sectional_stiffness(ea, shear, shear, gj, ei2, ei3)
            for ea, gj, ei2, ei3 in zip(lin("EA"), lin("GJ"), lin("EI2"), lin("EI3"), strict=True)
        ]
    )
    # centre of mass aft of the beam: in the section plane along e2 ('section'), or along the
    # streamwise chord x of A ('streamwise', B components frames[e]^T x)
    xi = cg_const + cg_chord * chord
    aft_B = np.tile([0.0, 1.0, 0.0], (n_elements, 1))
    if cg_axis == "streamwise":
        aft_B = frames[:, 0, :]  # row x of each triad = the B components of the x axis of A
    J23 = max(inertia_ratio, 1e-3)  # a floor of 1e-3: every rotational DOF keeps some inertia
    M = np.stack(
        [
            sectional_mass(mm, x * d, (ii, J23 * ii, J23 * ii))
            for mm, x, d, ii in zip(m, xi, aft_B, I1, strict=True)
        ]
    )
    return Beam(name, pos, K, M, frames)


def sfw(
    mass_span_fraction: float = 0.1,
    n_elements: int = 20,
    m_chordwise: int = 8,
    n_span_per_element: int = 1,
    sweep_deg: float = 21.4,
    semi_span: float = 4.0,
    root_x: float = 0.3805,
    cg_const: float = -0.2336,
    cg_chord: float = 0.3150,
    ea_chord_fraction: float = 0.3805 / 1.15,
    shear_stiffness: float = 1.0e9,
    section_inertia_ratio: float = 0.5,
    section_cg_axis: str = "streamwise",
    lumped_offset_axis: str = "streamwise",
    lumped_inertia_axis: str = "pitch",
) -> Aircraft:
    """The Swept Flying Wing, free-free, with the lumped masses at ``mass_span_fraction``.

    The last four parameters are readings of what the paper leaves open
    (docs/sfw-reconstruction.md). ``section_inertia_ratio`` a gives the sections
    J = diag(I1, a I1, a I1) about their centre of mass (0.5: a cross-section's J1 = J2 + J3;
    values below 1e-3 are raised to 1e-3); ``section_cg_axis`` puts the section
    centre of mass aft along e2 in the section plane ('section') or along the streamwise chord
    ('streamwise'); ``lumped_offset_axis`` puts the lumped masses 0.1 m aft along x
    ('streamwise') or along e2 ('section'); their 5 kg m2 are about the aircraft pitch axis y
    ('pitch') or about the beam axis e1 ('beam').
    """
    params = dict(locals())  # the arguments as given: Aircraft.parameters
    if not 0.0 < mass_span_fraction < 1.0:
        raise CaseError("mass_span_fraction", mass_span_fraction, "a span fraction in (0, 1)")
    for field, value, allowed in (
        ("section_cg_axis", section_cg_axis, ("section", "streamwise")),
        ("lumped_offset_axis", lumped_offset_axis, ("section", "streamwise")),
        ("lumped_inertia_axis", lumped_inertia_axis, ("pitch", "beam")),
    ):
        if value not in allowed:
            raise CaseError(field, value, " or ".join(repr(a) for a in allowed))
    try:
        ratio = float(section_inertia_ratio)
    except (TypeError, ValueError):
        ratio = float("nan")
    if not 0.0 <= ratio < np.inf:
        raise CaseError("section_inertia_ratio", section_inertia_ratio, "a finite number >= 0")
    if n_elements < 2:
        raise CaseError("n_elements", n_elements, "an integer >= 2 (elements per wing)")
    k = mass_span_fraction * n_elements
    if abs(k - round(k)) > 1e-9 or round(k) == 0:
        raise CaseError(
            "n_elements",
            n_elements,
            f"a multiple of 1/{mass_span_fraction:g} so that a node lies at the lumped masses",
        )
    sweep = np.radians(sweep_deg)
    args = (n_elements, sweep, semi_span, root_x, cg_const, cg_chord, shear_stiffness)
    args += (ratio, section_cg_axis)
    right = _wing_beam("right_wing", 1.0, *args)
    left = _wing_beam("left_wing", -1.0, *args)
    node = int(round(k))
    beams = [right, left]
    structure = build_structure(beams)

    def lumped(b: Beam) -> LumpedMass:
        e1, e2 = b.frame_B[node][:, 0], b.frame_B[node][:, 1]  # outboard triad at the mass node
        aft = (
            np.array([1.0, 0.0, 0.0]) if lumped_offset_axis == "streamwise" else np.sign(e2[0]) * e2
        )
        axis = np.array([0.0, 1.0, 0.0]) if lumped_inertia_axis == "pitch" else e1
        inertia = LUMPED_PITCH_INERTIA * np.outer(axis, axis)
        return LumpedMass(
            int(structure.beam_nodes[b.name][node]),
            LUMPED_MASS_KG,
            LUMPED_OFFSET_AFT * aft,
            inertia,
        )

    masses = tuple(lumped(b) for b in beams)
    structure = build_structure(beams, lumped_masses=masses)
    ns = n_elements + 1
    chord = ROOT["chord"] + (TIP["chord"] - ROOT["chord"]) * np.linspace(0, 1, ns)

    def station(frac: float) -> int:
        return int(round(frac * n_elements))

    flaps = [
        ("inboard", 0.15, 0.35),
        ("outboard1", 0.45, 0.65),
        ("outboard2", 0.65, 0.85),
        ("outboard3", 0.85, 1.0),
    ]
    surfaces = []
    for b, tag in ((right, "right"), (left, "left")):
        cs = tuple(
            ControlSurface(f"{tag}_{name}", (station(a), station(z)), 0.8) for name, a, z in flaps
        )
        surfaces.append(
            LiftingSurface(
                name=b.name,
                nodes=structure.beam_nodes[b.name],
                chord=chord,
                elastic_axis=np.full(ns, ea_chord_fraction),
                chord_dir_A=np.tile([1.0, 0.0, 0.0], (ns, 1)),
                m_chordwise=m_chordwise,
                n_span_per_element=n_span_per_element,
                control_surfaces=cs,
            )
        )
    return Aircraft(
        name="sfw",
        structure=structure,
        surfaces=tuple(surfaces),
        parameters=params,
        description=f"Swept Flying Wing, lumped masses at {100 * mass_span_fraction:g} % span",
    )
