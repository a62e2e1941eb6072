"""Import a Nastran beam-stick bulk-data deck (read by pyNastran) as a flexwing case.

    aircraft = flexwing.io.nastran.read_deck("bah_plane.bdf")
    imported = flexwing.io.nastran.import_deck("bah_plane.bdf", partial_spc="clamp")

pyNastran 1.4.1 still calls ``np.in1d``, which numpy 2.4 removed; ``np.in1d`` is set to its
documented replacement ``np.isin`` before pyNastran is imported (docs/import.md: why flexwing
keeps numpy 2 and how pyNastran is installed).

Frame A is the coordinate system of the AERO card (ACSID: x along the flow, so aft), or the
basic system without one. A CBAR/CBEAM's section axes: flexwing's e2 is the element's z axis,
e3 = e1 x e2 = -y, so EI2 = E I1 (plane 1) and EI3 = E I2 (plane 2). Grids tied by RBE2/RBAR
carry their CONM2 to the independent grid as a lumped mass with offset. An AESURF becomes a
trailing-edge flap over the beam stations nearest its AELIST's boxes, hinged at their leading
box edge.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexwing import checks
from flexwing.errors import CaseError
from flexwing.io.case_writer import FlightCondition, ImportedCase
from flexwing.model.parts import Aircraft

# cards imported into the case
STRUCTURE_CARDS = {"GRID", "CBAR", "CBEAM", "PBAR", "PBARL", "PBEAM", "MAT1", "CONM2", "RBAR",
                   "RBE2", "SPC1", "SPC", "CORD2R", "CORD1R", "CAERO1", "AERO", "AESURF",
                   "AELIST"}  # fmt: skip
# cards read for the flight condition or only noted
NOTED_CARDS = {
    "PAERO1": "doublet-lattice panel properties: flexwing's lattice is a vortex lattice",
    "SPLINE1": "splines: flexwing attaches the lattice to the beam nodes it is built on",
    "SPLINE2": "splines: flexwing attaches the lattice to the beam nodes it is built on",
    "SET1": "grid sets of the splines",
    "MKAERO1": "reduced frequencies and Mach numbers of the DLM (flexwing's UVLM is in time)",
    "MKAERO2": "reduced frequencies and Mach numbers of the DLM (flexwing's UVLM is in time)",
    "FLUTTER": "flutter method: read for its density and speeds",
    "FLFACT": "density, Mach and speed lists: read for the flight condition",
    "EIGR": "eigenvalue method (flexwing's modal analysis has its own)",
    "EIGRL": "eigenvalue method (flexwing's modal analysis has its own)",
    "TABDMP1": "modal structural damping: not imported (flexwing's beam is undamped)",
    "PARAM": "solution parameters",
    "ENDDATA": "end of the deck",
}
# shear stiffness of a shear-rigid bar (PBAR K1, K2 blank): 100 E A, far above the bending
# stiffness of a slender bar, without the ill-conditioning of an infinite one
SHEAR_RIGID_FACTOR = 100.0


def _pynastran():
    if not hasattr(np, "in1d"):  # removed in numpy 2.4; pyNastran 1.4.1 still calls it
        np.in1d = lambda a, b, **kw: np.isin(a, b, **kw).ravel()  # noqa: NPY201
    try:
        from pyNastran.bdf.bdf import read_bdf
    except ImportError:
        raise CaseError(
            "nastran import",
            "pyNastran not installed",
            "pip install --no-deps pyNastran==1.4.1 cpylog docopt-ng colorama (docs/import.md)",
        ) from None
    return read_bdf


CRASH_DUMP = "pyNastran_crash.bdf"


def read_model(path: str | os.PathLike[str]):
    """The pyNastran BDF model of a deck (includes resolved), CaseError on a reader error."""
    p = Path(path)
    if not p.is_file():
        raise CaseError("nastran deck", str(p), "an existing bulk-data file")
    read_bdf = _pynastran()
    crash = Path(CRASH_DUMP)  # pyNastran dumps the lines it read here when an INCLUDE fails
    had_crash = crash.exists()
    try:
        model = read_bdf(str(p), xref=False, debug=None)
        _check_aesurf_lists(model)  # before pyNastran's cross-reference names only the AELIST
        model.cross_reference()
        return model
    except CaseError:
        raise
    except Exception as exc:  # pyNastran raises many kinds; one line naming the deck
        if not had_crash:
            crash.unlink(missing_ok=True)  # not the user's file: leave their folder as it was
        message = " ".join(str(exc).split())[:200]
        message = message.replace(f"Check the end of '{CRASH_DUMP}' ", "")
        raise CaseError("nastran deck", str(p), f"a deck pyNastran reads ({message})") from None


def _check_aesurf_lists(model) -> None:
    """Every AESURF names AELISTs of the deck."""
    for aesurf in getattr(model, "aesurf", {}).values():
        for key in ("aelist_id1", "aelist_id2"):
            sid = getattr(aesurf, key)
            if sid and sid not in model.aelists:
                raise CaseError(
                    f"AESURF {aesurf.aesurf_id} {aesurf.label} ALID{key[-1]}",
                    sid,
                    f"an AELIST of the deck ({sorted(model.aelists) or 'none'})",
                )


def check_cards(model, notes: list[str]) -> None:
    """Every card is imported or noted; any other card is refused by name."""
    for card, count in sorted(model.card_count.items()):
        if card in STRUCTURE_CARDS:
            continue
        if card in NOTED_CARDS:
            notes.append(f"{card} x{count} ignored: {NOTED_CARDS[card]}")
            continue
        raise CaseError(
            f"card {card}",
            count,
            "a supported card: " + ", ".join(sorted(STRUCTURE_CARDS | set(NOTED_CARDS))),
        )


def frame_A(model) -> tuple[NDArray, NDArray]:
    """(rotation basic -> A, origin in basic): the AERO card's ACSID system, else basic."""
    aero = getattr(model, "aero", None)
    if aero is None or not aero.acsid:
        return np.eye(3), np.zeros(3)
    cs = model.coords[aero.acsid]
    return np.asarray(cs.beta(), float), np.asarray(cs.origin, float)


def _bar_chain(model) -> list:
    """The CBAR/CBEAM elements as one chain root to tip; CaseError on a branch or a gap."""
    bars = [e for e in model.elements.values() if e.type in ("CBAR", "CBEAM")]
    other = sorted({e.type for e in model.elements.values()} - {"CBAR", "CBEAM"})
    if other:
        raise CaseError(f"card {other[0]}", "element", "CBAR or CBEAM beam elements")
    if not bars:
        raise CaseError("card CBAR", 0, "at least one CBAR or CBEAM")
    ends = {}
    for e in bars:
        for n in e.node_ids:
            ends.setdefault(n, []).append(e)
    for n, es in ends.items():
        if len(es) > 2:
            raise CaseError(
                f"GRID {n}",
                [e.eid for e in es],
                "at most two bars per grid (a single beam: branched stick models are not imported)",
            )
    tips = [n for n, es in ends.items() if len(es) == 1]
    if len(tips) != 2:
        raise CaseError(
            "CBAR connectivity",
            sorted(tips),
            "one chain of bars with two ends (a gap or a loop between the bars)",
        )
    spc_grids = {n for spcs in model.spcs.values() for s in spcs for n in s.node_ids}
    start = tips[0] if tips[0] in spc_grids or tips[1] not in spc_grids else tips[1]
    chain, node, prev = [], start, None
    while True:
        nxt = [e for e in ends[node] if e is not prev]
        if not nxt:
            break
        e = nxt[0]
        a, b = e.node_ids
        chain.append((e, node, b if a == node else a))
        node, prev = chain[-1][2], e
    if len(chain) != len(bars):
        raise CaseError("CBAR connectivity", [e.eid for e in bars], "one connected chain")
    return chain


def _section(e, notes: list[str]) -> dict[str, Any]:
    """The case-file stiffness scalars of a bar (module docstring: EI2 = E I1) and its mass
    per length ``mu``."""
    prop, mat = e.pid_ref, e.pid_ref.mid_ref
    if mat.type != "MAT1":
        raise CaseError(f"card {mat.type}", mat.mid, "MAT1 (isotropic material)")
    if prop.type == "PBEAM":
        notes.append(f"PBEAM {prop.pid}: the properties at end A are used along the element")
    A, I1, I2, J = (float(f()) for f in (prop.Area, prop.I11, prop.I22, prop.J))
    if min(A, I1, I2, J) <= 0:
        raise CaseError(f"{prop.type} {prop.pid}", [A, I1, I2, J], "A, I1, I2, J > 0")
    E, G = float(mat.e), float(mat.g)
    k1, k2 = (getattr(prop, "k1", None), getattr(prop, "k2", None))
    shear = [SHEAR_RIGID_FACTOR * E * A if k is None or k >= 1e7 else k * G * A for k in (k1, k2)]
    return {"EA": E * A, "GA2": shear[1], "GA3": shear[0], "GJ": G * J, "EI2": E * I1,
            "EI3": E * I2, "mu": float(prop.MassPerLength())}  # fmt: skip


def _rigid_map(model) -> dict[int, int]:
    """Dependent grid -> independent grid of the RBE2/RBAR ties (chains resolved)."""
    parent: dict[int, int] = {}
    for r in model.rigid_elements.values():
        if r.type == "RBE2":
            for g in r.Gmi_node_ids:
                parent[g] = r.gn
        elif r.type == "RBAR":  # CNA = 123456: GA independent, GB follows it
            independent_a = set(str(r.cna or "")) >= set("123456")
            parent[r.gb if independent_a else r.ga] = r.ga if independent_a else r.gb
        else:
            raise CaseError(f"card {r.type}", r.eid, "RBE2 or RBAR rigid ties")
    resolved = {}
    for g in parent:
        root, seen = g, set()
        while root in parent and root not in seen:
            seen.add(root)
            root = parent[root]
        resolved[g] = root
    return resolved


def import_deck(
    path: str | os.PathLike[str],
    refine: int = 4,
    partial_spc: str = "free",
    name: str | None = None,
) -> ImportedCase:
    """The case document of a beam-stick deck, with the notes of what was ignored or
    approximated. Each bar becomes ``refine`` elements. ``partial_spc``: a grid constrained in
    some but not all six components is left free ("free") or clamped ("clamp")."""
    checks.at_least("refine", refine, 1, "elements per bar")
    if partial_spc not in ("free", "clamp"):
        raise CaseError("partial_spc", partial_spc, "'free' or 'clamp'")
    model = read_model(path)
    notes: list[str] = []
    check_cards(model, notes)
    R, origin = frame_A(model)
    to_A = lambda x: R @ (np.asarray(x, float) - origin)  # noqa: E731
    chain = _bar_chain(model)
    grids = [chain[0][1]] + [c[2] for c in chain]
    pos = np.array([to_A(model.nodes[g].get_position()) for g in grids])
    root, tip = pos[0], pos[-1]
    d = tip - root
    s_grid = (pos - root) @ d / (d @ d)
    off = np.linalg.norm(pos - root - np.outer(s_grid, d), axis=1)
    if off.max() > 1e-9 * np.linalg.norm(d):
        k = int(np.argmax(off))
        raise CaseError(f"GRID {grids[k]}", pos[k].tolist(), "grids of the bars on a line")
    s_grid[0], s_grid[-1] = 0.0, 1.0
    t = np.arange(refine) / refine
    stations = np.concatenate([(s_grid[:-1, None] * (1 - t) + s_grid[1:, None] * t).ravel(), [1.0]])
    masses, total = _lumped_masses(model, grids, refine, to_A, R, notes)
    sections, e2 = [], None
    length = float(np.linalg.norm(d))
    floor_mu = 1e-4 * max(total, 1e-300) / length
    for e, _, _ in chain:
        sec = _section(e, notes)
        mu = max(sec.pop("mu"), floor_mu)
        sec.update(mass_per_length=mu, inertia=[mu * 1.0, mu * 1.0, mu * 1.0])
        sections += [sec] * refine
        z_A = R @ _bar_z(e)
        e2 = z_A if e2 is None else e2
        if np.abs(z_A - e2).max() > 1e-9:
            raise CaseError(f"CBAR {e.eid}", z_A.tolist(), "one section orientation along the beam")
    notes.append(
        f"bars without mass get {floor_mu:.3g} kg/m with 1 m2 of radius of gyration "
        "(1e-4 of the deck's mass per length): a modal analysis needs mass at every free node"
    )
    notes.append(f"bars shear-rigid (PBAR K1, K2 blank): GA = {SHEAR_RIGID_FACTOR:g} EA")
    beam = {
        "name": "beam",
        "root": root.tolist(),
        "tip": tip.tolist(),
        "n_elements": len(chain) * refine,
        "e2_hint": e2.tolist(),
        "stations": stations.tolist(),
        "sections": sections,
    }
    doc: dict[str, Any] = {
        "name": name or Path(path).stem,
        "description": f"imported from Nastran {Path(path).name}",
        "beams": [beam],
        "lumped_masses": masses,
    }
    clamped = _constraints(model, grids, refine, partial_spc, notes)
    if clamped:
        doc["clamped"] = clamped
    surfaces = _surfaces(model, grids, stations, pos, refine, to_A, notes)
    if surfaces:
        doc["surfaces"] = surfaces
    return ImportedCase(doc, str(path), tuple(dict.fromkeys(notes)), _flight(model, notes))


def _bar_z(e) -> NDArray:
    """z axis of a bar in basic: x along GA->GB, y the part of the orientation vector normal."""
    a, b = (np.asarray(n.get_position(), float) for n in e.nodes_ref)
    x = (b - a) / np.linalg.norm(b - a)
    if e.g0 is not None:
        raise CaseError(f"{e.type} {e.eid}", e.g0, "an orientation vector X1-X3 (not G0)")
    v = np.asarray(e.x, float)
    y = v - (v @ x) * x
    y /= np.linalg.norm(y)
    return np.cross(x, y)


def _lumped_masses(model, grids, refine, to_A, R, notes) -> tuple[list, float]:
    rigid = _rigid_map(model)
    local = {g: k * refine for k, g in enumerate(grids)}
    out, total = [], 0.0
    for m in model.masses.values():
        if m.type != "CONM2":
            raise CaseError(f"card {m.type}", m.eid, "CONM2 point masses")
        g = rigid.get(m.nid, m.nid)
        if g not in local:
            raise CaseError(
                f"CONM2 {m.eid}", m.nid, "a grid of the beam or tied to one by RBE2/RBAR"
            )
        C = R @ np.asarray(m.cid_ref.beta().T if m.cid else np.eye(3))  # CID -> A
        at = to_A(model.nodes[m.nid].get_position()) + C @ np.asarray(m.X, float)
        offset = at - to_A(model.nodes[g].get_position())
        J = C @ np.asarray(m.Inertia(), float) @ C.T
        out.append(
            {
                "beam": "beam",
                "node": local[g],
                "mass": float(m.mass),
                "offset": offset.tolist(),
                "inertia": J.tolist(),
            }
        )
        total += float(m.mass)
        if g != m.nid:
            notes.append(
                f"CONM2 {m.eid} on grid {m.nid}, tied rigidly to grid {g}: a lumped "
                "mass with offset on the beam node"
            )
    return out, total


def _constraints(model, grids, refine, partial_spc, notes) -> list:
    local = {g: k * refine for k, g in enumerate(grids)}
    out = []
    for sid, spcs in model.spcs.items():
        for s in spcs:
            if s.type not in ("SPC1", "SPC"):
                raise CaseError(f"card {s.type}", sid, "SPC1 or SPC")
            comps = s.components if isinstance(s.components, list) else [s.components]
            for n, c in zip(s.node_ids, comps * len(s.node_ids), strict=False):
                full = set(str(c)) >= set("123456")
                if n not in local:
                    raise CaseError(f"{s.type} {sid}", n, "a grid of the beam")
                if full or partial_spc == "clamp":
                    out.append({"beam": "beam", "node": local[n]})
                if not full:
                    kept = "clamped" if partial_spc == "clamp" else "left free (free-free model)"
                    notes.append(
                        f"{s.type} {sid} components {c} on grid {n}: flexwing clamps all "
                        f"six or none; {kept}"
                    )
    return out


def _surfaces(model, grids, stations, pos, refine, to_A, notes) -> list:
    out = []
    for ca in model.caeros.values():
        if ca.type != "CAERO1":
            raise CaseError(f"card {ca.type}", ca.eid, "CAERO1 lifting surfaces")
    flap_caero = {a.aesurf_id: _caero_of(model, a.aelist_id1_ref) for a in _aesurfs(model)}
    span_axis = (pos[-1] - pos[0]) / np.linalg.norm(pos[-1] - pos[0])
    off_beam = {ca.eid: _splined_off_beam(model, ca, grids) for ca in model.caeros.values()}
    for ca in model.caeros.values():
        spline_grids = off_beam[ca.eid]
        if spline_grids:
            notes.append(
                f"CAERO1 {ca.eid} splined to grids {sorted(spline_grids)} off the beam "
                "(tied by RBAR): not imported"
            )
            continue
        p1, p2, p3, p4 = (to_A(p) for p in ca.get_points())
        y_le = (p4 - p1) @ span_axis
        node_pos = pos[0] + np.outer(stations, pos[-1] - pos[0])
        eta = ((node_pos - p1) @ span_axis) / y_le
        if eta.min() < -1e-9 or eta.max() > 1 + 1e-9:
            raise CaseError(
                f"CAERO1 {ca.eid}",
                [float(eta.min()), float(eta.max())],
                "beam nodes within the panel's span",
            )
        le = p1 + np.outer(eta, p4 - p1)
        te = p2 + np.outer(eta, p3 - p2)
        chord = np.linalg.norm(te - le, axis=1)
        ea = np.einsum("ij,ij->i", node_pos - le, te - le) / chord**2
        if eta.max() < 1 - 1e-9:
            notes.append(
                f"CAERO1 {ca.eid}: the panel beyond the beam tip (span fraction "
                f"{eta.max():.3f} to 1) is not modelled"
            )
        if ca.lspan or ca.lchord:
            notes.append(f"CAERO1 {ca.eid}: AEFACT divisions replaced by uniform panels")
        n_span = max(
            1, round(int(ca.nspan or 1) * float(eta.max() - eta.min()) / len(stations[:-1]))
        )
        flaps = [
            _control_surface(model, a, ca, (p1, p2, p3, p4), eta, to_A, off_beam, notes)
            for a in _aesurfs(model)
            if flap_caero[a.aesurf_id] is ca
        ]
        out.append(
            {
                "beam": "beam",
                "name": f"caero{ca.eid}",
                "chord_root": float(chord[0]),
                "elastic_axis": float(ea[0]),
                "chords": chord.tolist(),
                "elastic_axes": ea.tolist(),
                "m_chordwise": int(ca.nchord or 1),
                "n_span_per_element": n_span,
            }
            | ({"control_surfaces": flaps} if flaps else {})
        )
    imported = {s["name"] for s in out}
    for a in _aesurfs(model):
        ca = flap_caero[a.aesurf_id]
        if f"caero{ca.eid}" not in imported:
            notes.append(f"AESURF {a.aesurf_id} {a.label} on CAERO1 {ca.eid}: not imported")
    return out


def _splined_off_beam(model, caero, grids) -> set[int]:
    """The grids a CAERO is splined to when none is a beam grid (the CAERO is not imported)."""
    splined = {g for sp in model.splines.values() if sp.caero == caero.eid for g in sp.setg_ref.ids}
    return set() if splined & set(grids) else splined


# A flexwing hinge lies at one chord fraction along the flap: the deck's hinge line may wander
# from it by this much of the chord (and leave the panel's plane by this many radians)
HINGE_TOLERANCE = 0.02
# a station or hinge this close (span or chord fraction) to a box edge is on it
EDGE_TOLERANCE = 1e-6


def _aesurfs(model) -> list:
    return [model.aesurf[k] for k in sorted(getattr(model, "aesurf", {}))]


def _caero_of(model, aelist):
    """The CAERO1 holding every box of an AELIST; CaseError naming the boxes outside one."""
    boxes = np.asarray(aelist.elements, int)
    for ca in model.caeros.values():
        inside = (boxes >= ca.eid) & (boxes < ca.eid + ca.npanels)
        if inside.any():
            if not inside.all():
                raise CaseError(
                    f"AELIST {aelist.sid}",
                    boxes[~inside].tolist(),
                    f"boxes of one CAERO1 ({ca.eid}: {ca.eid}..{ca.eid + ca.npanels - 1})",
                )
            return ca
    raise CaseError(f"AELIST {aelist.sid}", boxes.tolist(), "box ids of a CAERO1")


def _box_block(ca, aelist) -> tuple[int, int, int, int]:
    """(first, last chordwise box, first, last spanwise strip) of an AELIST that fills a block of
    a CAERO1 (box id = EID + NCHORD j + i); CaseError when the boxes leave gaps."""
    nchord = ca.shape[0]
    j, i = np.divmod(np.asarray(aelist.elements, int) - ca.eid, nchord)
    block = {(a, b) for a in range(j.min(), j.max() + 1) for b in range(i.min(), i.max() + 1)}
    if set(zip(j.tolist(), i.tolist(), strict=True)) != block:
        raise CaseError(
            f"AELIST {aelist.sid}",
            aelist.elements,
            f"boxes filling one spanwise x chordwise block of CAERO1 {ca.eid}: strips "
            f"{j.min()}..{j.max()} x chordwise boxes {i.min()}..{i.max()}",
        )
    return int(i.min()), int(i.max()), int(j.min()), int(j.max())


def _hinge_axis(cs, to_A) -> NDArray:
    """The y axis of the AESURF's hinge system CID1 in frame A (a unit vector)."""
    return to_A(np.asarray(cs.origin) + np.asarray(cs.beta(), float)[1]) - to_A(cs.origin)


def _hinge_fractions(cs, corners, etas, to_A) -> NDArray:
    """Chord fraction at which the hinge line (the y axis of the AESURF's CID1) crosses the
    panel's chord at each span fraction (least squares: a hinge slightly off the plane)."""
    p1, p2, p3, p4 = corners
    origin, y_h = to_A(cs.origin), _hinge_axis(cs, to_A)
    out = []
    for eta in etas:
        le, te = p1 + eta * (p4 - p1), p2 + eta * (p3 - p2)
        (_, f), *_ = np.linalg.lstsq(np.stack([y_h, le - te], axis=1), le - origin, rcond=None)
        out.append(float(f))
    return np.asarray(out)


def _control_surface(model, aesurf, ca, corners, eta, to_A, off_beam, notes) -> dict[str, Any]:
    """The flap of an AESURF on the surface of CAERO1 ``ca``: stations nearest the span of its
    boxes, hinge at the leading edge of its boxes (the boxes Nastran deflects)."""
    where = f"AESURF {aesurf.aesurf_id} {aesurf.label}"
    aelist = aesurf.aelist_id1_ref
    i0, i1, j0, j1 = _box_block(ca, aelist)
    x, y = ca.xy  # box edges: chord and span fractions
    if i1 != len(x) - 2 or i0 == 0:
        raise CaseError(
            f"AELIST {aelist.sid}",
            f"chordwise boxes {i0}..{i1}",
            f"a trailing-edge flap: boxes from aft of the leading edge to box {len(x) - 2}",
        )
    eta_a, eta_b = float(y[j0]), float(y[j1 + 1])
    if eta_a >= eta.max() - EDGE_TOLERANCE:
        raise CaseError(
            where,
            [eta_a, eta_b],
            f"boxes within the beam's span of CAERO1 {ca.eid} (up to {eta.max():.4g})",
        )
    first = int(np.argmin(np.abs(eta - eta_a)))
    last = int(np.argmin(np.abs(eta - min(eta_b, eta.max()))))
    if first >= last:
        raise CaseError(where, [eta_a, eta_b], "boxes spanning at least one beam element")
    if max(abs(eta[first] - eta_a), abs(eta[last] - eta_b)) > EDGE_TOLERANCE:
        notes.append(
            f"{where}: boxes at span fraction {eta_a:.4g} to {eta_b:.4g} of CAERO1 {ca.eid} "
            f"become stations {first}..{last} (span fraction {eta[first]:.4g} to "
            f"{eta[last]:.4g}), the nearest beam stations"
        )
    hinge = round(float(x[i0]), 12)  # linspace edges: 0.7000000000000001 -> 0.7
    _check_hinge(where, aesurf, corners, (eta_a, eta_b), hinge, to_A, notes)
    if aesurf.aelist_id2:
        ca2 = _caero_of(model, aesurf.aelist_id2_ref)
        if not off_beam[ca2.eid]:
            raise CaseError(
                f"{where} ALID2",
                aesurf.aelist_id2,
                "boxes on a surface not imported (a flexwing control surface is one box set)",
            )
        notes.append(f"{where}: ALID2 boxes on CAERO1 {ca2.eid}, not imported: not modelled")
    if aesurf.eff != 1.0:
        notes.append(f"{where}: EFF {aesurf.eff:g} not imported (flexwing: full effectiveness)")
    return {
        "name": aesurf.label,
        "first_station": first,
        "last_station": last,
        "hinge_chord": hinge,
    }


def _check_hinge(where, aesurf, corners, span, hinge, to_A, notes) -> None:
    """The AESURF's hinge line (y axis of CID1) lies along the panel's span at one chord
    fraction: CaseError when it does not; notes when it is off the box edge or reversed."""
    cs = aesurf.cid1_ref
    p1, p2, p3, p4 = corners
    y_h = _hinge_axis(cs, to_A)
    normal = np.cross(p4 - p1, p2 - p1)
    normal /= np.linalg.norm(normal)
    spanwise = (p4 - p1) / np.linalg.norm(p4 - p1)
    f = _hinge_fractions(cs, corners, span, to_A)
    out_of_plane = abs(float(y_h @ normal))
    if abs(y_h @ spanwise) < 0.5 or out_of_plane > HINGE_TOLERANCE or np.ptp(f) > HINGE_TOLERANCE:
        raise CaseError(
            f"{where} {cs.type} {cs.cid}",
            [round(float(v), 4) for v in f],
            f"a hinge line along the panel's span: one chord fraction over the flap (within "
            f"{HINGE_TOLERANCE:g}) and in the panel's plane (y axis {np.round(y_h, 4).tolist()})",
        )
    if abs(f.mean() - hinge) > EDGE_TOLERANCE:
        notes.append(
            f"{where}: hinge line of {cs.type} {cs.cid} at {f.mean():.4g} of the chord (mean "
            f"over the flap), not on a box edge: hinged at the flap's leading box edge, "
            f"{hinge:.4g} of the chord (the boxes Nastran deflects)"
        )
    if y_h @ spanwise < 0:
        notes.append(
            f"{where}: the hinge axis points to the root, so Nastran's positive deflection is "
            "trailing edge up; flexwing's is trailing edge down (the opposite sign)"
        )


def _flight(model, notes) -> FlightCondition | None:
    aero = getattr(model, "aero", None)
    if aero is None:
        return None
    rho, speeds = float(aero.rho_ref), []
    flutters = getattr(model, "flutters", {})
    if flutters:
        f = flutters[min(flutters)]
        rho *= float(model.flfacts[f.density].factors[0])
        speeds = [float(v) for v in model.flfacts[f.reduced_freq_velocity].factors]
        notes.append(
            f"FLUTTER {f.sid}: density {rho:g} kg/m3, speeds {min(map(abs, speeds)):g} to "
            f"{max(map(abs, speeds)):g} m/s (the flight condition below takes the lowest)"
        )
    return FlightCondition(min(abs(v) for v in speeds) if speeds else float(aero.velocity), rho)


def read_deck(path: str | os.PathLike[str], refine: int = 4, partial_spc: str = "free") -> Aircraft:
    """The Aircraft of a Nastran beam-stick deck (see :func:`import_deck`)."""
    return import_deck(path, refine, partial_spc).aircraft()
