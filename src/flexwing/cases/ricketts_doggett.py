"""Ricketts & Doggett (NASA TP-1685, 1980) forward-swept flat-plate cantilever wings.

Reduction to a beam (docs/references.md A1, reproduces the paper's Table 2 beam column): the beam
runs along the swept mid-chord line, length 0.508/cos(sweep), sections normal to the beam with
normal chord c_n = 0.127 cos(sweep); EI2 (flapwise) = E c_n t^3/12, GJ = G c_n t^3/3,
m = rho c_n t, torsional inertia rho t c_n^3/12 (plus the small rho c_n t^3/12), elastic axis and
centre of mass at mid-chord. The plate is stiff in its plane: EA = E c_n t, EI3 = E c_n^3 t/12,
GA2 = GA3 = 5/6 G c_n t. E = 2 G (1 + nu). Clamped at the root (the wind-tunnel wall), which is
also a mirror plane for the aerodynamics (``mirror=True`` on the lifting surface).
"""

from __future__ import annotations

import numpy as np

from flexwing.errors import CaseError
from flexwing.model.parts import (
    Aircraft,
    LiftingSurface,
    beam_from_table,
    build_structure,
    sectional_mass,
    sectional_stiffness,
)

CHORD = 0.127  # m, streamwise
SEMI_SPAN = 0.508  # m, normal to the free stream
THICKNESS = 0.00229  # m
DENSITY = 2712.0  # kg/m3
SHEAR_MODULUS = 26e9  # Pa
POISSON = 0.32
YOUNG = 2 * SHEAR_MODULUS * (1 + POISSON)


def ricketts_doggett(
    sweep_deg: float = 0.0,
    n_elements: int = 20,
    m_chordwise: int = 8,
    n_span_per_element: int = 1,
    mirror: bool = True,
) -> Aircraft:
    """The Ricketts & Doggett wing at ``sweep_deg`` (negative = forward sweep), clamped root."""
    params = dict(locals())  # the arguments as given: Aircraft.parameters
    if not -60.0 <= sweep_deg <= 60.0:
        raise CaseError("sweep_deg", sweep_deg, "a sweep angle in [-60, 60] deg")
    lam = np.radians(sweep_deg)
    cn = CHORD * np.cos(lam)
    t = THICKNESS
    E, G, rho = YOUNG, SHEAR_MODULUS, DENSITY
    S = sectional_stiffness(
        EA=E * cn * t,
        GA2=5 / 6 * G * cn * t,
        GA3=5 / 6 * G * cn * t,
        GJ=G * cn * t**3 / 3,
        EI2=E * cn * t**3 / 12,
        EI3=E * cn**3 * t / 12,
    )
    inertia = rho * np.array([t * cn**3 / 12 + cn * t**3 / 12, cn * t**3 / 12, t * cn**3 / 12])
    Ms = sectional_mass(rho * cn * t, (0.0, 0.0, 0.0), inertia)
    tip = (SEMI_SPAN * np.tan(lam), SEMI_SPAN, 0.0)
    beam = beam_from_table(
        "wing", (0.0, 0.0, 0.0), tip, n_elements, S, Ms, e2_hint_A=(1.0, 0.0, 0.0)
    )
    structure = build_structure([beam], clamped_nodes=[0])
    nodes = structure.beam_nodes["wing"]
    ns = len(nodes)
    surface = LiftingSurface(
        name="wing",
        nodes=nodes,
        chord=np.full(ns, CHORD),
        elastic_axis=np.full(ns, 0.5),
        chord_dir_A=np.tile([1.0, 0.0, 0.0], (ns, 1)),
        m_chordwise=m_chordwise,
        n_span_per_element=n_span_per_element,
        mirror=mirror,
    )
    return Aircraft(
        name="ricketts-doggett",
        structure=structure,
        surfaces=(surface,),
        parameters=params,
        description=f"Ricketts & Doggett flat-plate wing, {sweep_deg:g} deg sweep, clamped root",
        rho=1.0,  # kg/m3: the density of Simpson & Palacios' flutter analyses (Table 3)
    )
