"""Import a SHARPy case (``<case>.fem.h5``, ``<case>.aero.h5``, ``<case>.sharpy``).

    aircraft = flexwing.io.sharpy.read_case("path/to/smith")          # folder or prefix
    imported = flexwing.io.sharpy.import_case("path/to/smith/case")   # document + notes

Conventions (docs/import.md): SHARPy's frame A is flexwing's (x aft, y starboard, z up). Its
material frame B has x along the element and y along ``frame_of_reference_delta``; flexwing's
e2 is set to the same vector (``e2_hint``), so SHARPy's 6x6 stiffness and mass (about the
reference line, frame B) carry over unchanged. The mass is written as mass per length, cg offset
and inertia about the cg (flexwing's form): J_cg = J_ref + m xi^ xi^. A three-noded element
(end0, end1, mid) becomes two two-noded elements with its properties. Lumped-mass positions and
inertias are in the B frame of their node and become frame-A offsets and inertias.
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexwing import checks
from flexwing.errors import CaseError
from flexwing.io.case_writer import FlightCondition, ImportedCase
from flexwing.model.parts import Aircraft, element_frames, points_along, skew
from flexwing.model.schema import STIFFNESS_NAMES

# a beam is straight when every node lies on its root-tip line to this fraction of its length
STRAIGHT_TOL = 1e-9


def case_files(path: str | os.PathLike[str]) -> tuple[Path, Path, Path | None]:
    """The .fem.h5, .aero.h5 and (if present) .sharpy files of a folder or a case prefix."""
    p = Path(path)
    if p.is_dir():
        fems = sorted(p.glob("*.fem.h5"))
        if len(fems) != 1:
            raise CaseError(
                "sharpy case", str(p), f"a folder with one <case>.fem.h5 (found {len(fems)})"
            )
        prefix = Path(str(fems[0])[: -len(".fem.h5")])
    else:
        prefix = Path(re.sub(r"\.(fem\.h5|aero\.h5|sharpy)$", "", str(p)))
    fem, aero, cfg = (Path(f"{prefix}{ext}") for ext in (".fem.h5", ".aero.h5", ".sharpy"))
    for f in (fem, aero):
        if not f.is_file():
            raise CaseError("sharpy case", str(f), "an existing SHARPy input file")
    return fem, aero, cfg if cfg.is_file() else None


def _read(h5file, name: str, required: bool = True) -> Any:
    if name not in h5file:
        if not required:
            return None
        raise CaseError(
            f"{Path(h5file.filename).name}:{name}", "missing", "the dataset (see docs/import.md)"
        )
    return h5file[name][()]


def read_config(path: Path | None) -> dict[str, dict[str, str]]:
    """The ``key = value`` lines of a ConfigObj ``.sharpy`` file, by (innermost) section."""
    sections: dict[str, dict[str, str]] = {}
    current = sections.setdefault("", {})
    if path is None:
        return sections
    stack: list[str] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        text = line.strip()
        head = re.fullmatch(r"(\[+)\s*([^\]]+?)\s*\]+", text)
        if head:
            depth = len(head.group(1))
            stack = stack[: depth - 1] + [head.group(2)]
            current = sections.setdefault(".".join(stack), {})
        elif "=" in text and not text.startswith("#"):
            key, _, value = text.partition("=")
            current[key.strip()] = value.strip()
    return sections


def _number(cfg: dict[str, dict[str, str]], section: str, key: str) -> float | None:
    for name, values in cfg.items():
        if (name == section or name.endswith("." + section) or section == "*") and key in values:
            try:
                return float(values[key])
            except ValueError:
                return None
    return None


def _on(value: str | None) -> bool:
    return value is not None and value.strip().lower() in ("on", "true", "1", "yes")


def flight_condition(cfg: dict[str, dict[str, str]]) -> FlightCondition | None:
    """Speed, density, incidence (from BeamLoader's orientation quaternion) and gravity."""
    speed = _number(cfg, "*", "u_inf")
    rho = _number(cfg, "*", "rho")
    if speed is None or rho is None:
        return None
    quat = cfg.get("BeamLoader", {}).get("orientation", "[1 0 0 0]")
    q = np.array([float(x) for x in quat.strip("[]").replace(",", " ").split()])
    alpha = float(np.degrees(2.0 * np.arctan2(q[2], q[0]))) if len(q) == 4 else 0.0
    gravity_on = any(_on(v.get("gravity_on")) for v in cfg.values())
    g = _number(cfg, "*", "gravity") or 9.81
    return FlightCondition(speed, rho, round(alpha, 10), g if gravity_on else 0.0)


def _free_flying(cfg: dict[str, dict[str, str]]) -> bool:
    flow = cfg.get("SHARPy", {}).get("flow", "")
    free_solvers = ("StaticTrim", "Trim", "DynamicCoupled", "NonLinearDynamic", "LinearAssembler")
    return _on(cfg.get("Modal", {}).get("rigid_body_modes")) or any(s in flow for s in free_solvers)


# ---------------------------------------------------------------------------------------------
# structure


def _chains(conn: NDArray, beam_number: NDArray) -> list[tuple[int, list[int], list[int]]]:
    """Per SHARPy beam: (beam id, node chain end0, mid, end1, mid, ..., element ids)."""
    out = []
    for b in dict.fromkeys(beam_number.tolist()):
        elems = [int(e) for e in np.nonzero(beam_number == b)[0]]
        chain = [int(conn[elems[0], 0])]
        for prev, e in zip([None] + elems[:-1], elems, strict=True):
            if int(conn[e, 0]) != chain[-1]:
                raise CaseError(
                    f"connectivities[{e}]",
                    conn[e].tolist(),
                    f"element {e} of beam {b} starting at node {chain[-1]}, where element "
                    f"{prev} ends (end0 of an element = end1 of the one before)",
                )
            chain += [int(conn[e, 2]), int(conn[e, 1])]
        out.append((int(b), chain, elems))
    return out


def _stations(pos: NDArray, where: str) -> NDArray:
    root, tip = pos[0], pos[-1]
    d = tip - root
    length = float(np.linalg.norm(d))
    s = (pos - root) @ d / length**2
    off = np.linalg.norm(pos - (root + s[:, None] * d), axis=1)
    if off.max() > STRAIGHT_TOL * length:
        k = int(np.argmax(off))
        raise CaseError(
            where,
            pos[k].tolist(),
            "nodes on a straight line root to tip (a kinked beam is not "
            "supported by the case file: split it into beams in SHARPy's beam_number)",
        )
    if np.any(np.diff(s) <= 0):
        raise CaseError(where, s.tolist(), "nodes in order from root to tip")
    s[0], s[-1] = 0.0, 1.0
    return s


def _section(K: NDArray, M: NDArray) -> dict[str, Any]:
    """A case-file section: six stiffness scalars if K is diagonal, else the 6x6; the mass as
    mass per length, cg and inertia about the cg when M has that form, else the 6x6."""
    sec: dict[str, Any] = {}
    if np.count_nonzero(K - np.diag(np.diag(K))) == 0:
        sec.update(zip(STIFFNESS_NAMES, map(float, np.diag(K)), strict=True))
    else:
        sec["stiffness"] = K.tolist()
    m = float(M[0, 0])
    X = M[3:, :3] / m if m > 0 else np.zeros((3, 3))
    xi = np.array([X[2, 1], X[0, 2], X[1, 0]])
    J_cg = M[3:, 3:] + m * skew(xi) @ skew(xi)
    rebuilt_ok = (
        m > 0
        and np.allclose(M[:3, :3], m * np.eye(3), rtol=1e-12, atol=0)
        and np.allclose(M[3:, :3], m * skew(xi), rtol=1e-12, atol=1e-14 * m)
        and np.allclose(M[:3, 3:], -m * skew(xi), rtol=1e-12, atol=1e-14 * m)
        and np.linalg.eigvalsh(0.5 * (J_cg + J_cg.T))[0] >= 0
    )
    if not rebuilt_ok:
        sec["mass"] = M.tolist()
        return sec
    sec["mass_per_length"] = m
    if np.any(xi != 0):
        sec["cg"] = xi.tolist()
    diag = np.count_nonzero(J_cg - np.diag(np.diag(J_cg))) == 0
    sec["inertia"] = np.diag(J_cg).tolist() if diag else J_cg.tolist()
    return sec


def _refined(values: list[float], refine: int) -> list[float]:
    """``refine - 1`` values linearly between consecutive ones."""
    v = np.asarray(values, dtype=float)
    t = np.arange(refine) / refine
    inner = (v[:-1, None] * (1 - t) + v[1:, None] * t).ravel()
    return [*inner.tolist(), float(v[-1])]


def _beams(fem, notes: list[str], refine: int = 1) -> tuple[list[dict], dict, dict]:
    """Case-file beams, SHARPy node -> (beam, local node), and per-beam SHARPy elements."""
    n_node = int(_read(fem, "num_node"))
    nne = int(_read(fem, "num_node_elem"))
    if nne != 3:
        raise CaseError("fem.h5:num_node_elem", nne, "3 (three-noded elements)")
    coords = np.asarray(_read(fem, "coordinates"), dtype=float)
    conn = np.asarray(_read(fem, "connectivities"), dtype=np.int64)
    n_elem = int(_read(fem, "num_elem"))
    if coords.shape != (n_node, 3):
        raise CaseError("fem.h5:coordinates", coords.shape, f"shape ({n_node}, 3)")
    if conn.shape != (n_elem, 3):
        raise CaseError("fem.h5:connectivities", conn.shape, f"shape ({n_elem}, 3)")
    if conn.min() < 0 or conn.max() >= n_node:
        e = int(np.argmax((conn < 0).any(1) | (conn >= n_node).any(1)))
        raise CaseError(
            f"fem.h5:connectivities[{e}]", conn[e].tolist(), f"node ids 0..{n_node - 1}"
        )
    used = np.zeros(n_node, bool)
    used[conn.ravel()] = True
    if not used.all():
        k = int(np.argmin(used))
        raise CaseError(f"fem.h5:coordinates[{k}]", coords[k].tolist(), "a node of some element")
    stiff_db = np.asarray(_read(fem, "stiffness_db"), dtype=float)
    mass_db = np.asarray(_read(fem, "mass_db"), dtype=float)
    elem_stiff = np.asarray(_read(fem, "elem_stiffness"), dtype=np.int64)
    elem_mass = np.asarray(_read(fem, "elem_mass"), dtype=np.int64)
    for name, idx, db in (
        ("elem_stiffness", elem_stiff, stiff_db),
        ("elem_mass", elem_mass, mass_db),
    ):
        if idx.shape != (n_elem,) or idx.min() < 0 or idx.max() >= len(db):
            bad = idx.tolist() if idx.shape != (n_elem,) else int(idx.max())
            raise CaseError(f"fem.h5:{name}", bad, f"{n_elem} indices into a table of {len(db)}")
    ford = np.asarray(_read(fem, "frame_of_reference_delta"), dtype=float)
    twist = _read(fem, "structural_twist", required=False)
    if twist is not None and np.any(np.asarray(twist) != 0):
        e = int(np.argmax(np.any(np.asarray(twist) != 0, axis=-1)))
        raise CaseError(
            f"fem.h5:structural_twist[{e}]",
            np.asarray(twist)[e].tolist(),
            "zeros (a structural twist is not imported: give it in SHARPy's stiffness axes)",
        )
    beam_number = np.asarray(_read(fem, "beam_number"), dtype=np.int64)
    beams, node_ref, beam_elems = [], {}, {}
    for b, chain, elems in _chains(conn, beam_number):
        name = f"beam{b}"
        where = f"fem.h5:coordinates[{chain}]"
        s = _stations(coords[chain], where)
        hints = ford[elems].reshape(-1, 3)
        if np.abs(hints - hints[0]).max() > 1e-12:
            raise CaseError(
                f"fem.h5:frame_of_reference_delta[{elems}]",
                hints.tolist(),
                "one vector per beam (split the beam where it changes)",
            )
        sections = []
        for e in elems:
            sec = _section(stiff_db[elem_stiff[e]], mass_db[elem_mass[e]])
            sections += [sec] * (2 * refine)
        beams.append(
            {
                "name": name,
                "root": coords[chain[0]].tolist(),
                "tip": coords[chain[-1]].tolist(),
                "n_elements": (len(chain) - 1) * refine,
                "e2_hint": hints[0].tolist(),
                "stations": _refined(s.tolist(), refine),
                "sections": sections,
            }
        )
        for k, node in enumerate(chain):
            node_ref.setdefault(node, (name, k * refine))
        beam_elems[name] = (chain, elems, refine)
    return beams, node_ref, beam_elems


def _node_frames(beams: list[dict]) -> dict[tuple[str, int], NDArray]:
    """Frame B (columns in A) at each (beam, local node): that of an element holding it."""
    frames = {}
    for b in beams:
        pos = points_along(b["root"], b["tip"], b["stations"])
        F = element_frames(pos, b["e2_hint"])
        for k in range(len(pos)):
            frames[(b["name"], k)] = F[min(k, len(F) - 1)]
    return frames


def _masses_loads_bcs(fem, cfg, node_ref, frames, notes) -> tuple[list, list, list]:
    ref = lambda n: {"beam": node_ref[n][0], "node": node_ref[n][1]}  # noqa: E731
    lumped = []
    lm = _read(fem, "lumped_mass", required=False)
    lm = np.zeros(1) if lm is None else np.atleast_1d(np.asarray(lm, float))
    if np.any(lm != 0):
        nodes = np.atleast_1d(_read(fem, "lumped_mass_nodes"))
        pos_B = np.asarray(_read(fem, "lumped_mass_position"), float).reshape(-1, 3)
        J_B = np.asarray(_read(fem, "lumped_mass_inertia"), float).reshape(-1, 3, 3)
        for k, (m, n) in enumerate(zip(lm, nodes, strict=True)):
            if m == 0 and not np.any(J_B[k]):
                continue
            if int(n) not in node_ref:
                raise CaseError(f"fem.h5:lumped_mass_nodes[{k}]", int(n), "a node of the model")
            C = frames[node_ref[int(n)]]
            lumped.append(
                {
                    **ref(int(n)),
                    "mass": float(m),
                    "offset": (C @ pos_B[k]).tolist(),
                    "inertia": (C @ J_B[k] @ C.T).tolist(),
                }
            )
    loads = []
    forces = _read(fem, "app_forces", required=False)
    if forces is not None and np.any(forces):
        for n in np.nonzero(np.any(forces != 0, axis=1))[0]:
            C = frames[node_ref[int(n)]]
            loads.append(
                {
                    **ref(int(n)),
                    "force": (C @ forces[n, :3]).tolist(),
                    "moment": (C @ forces[n, 3:]).tolist(),
                    "follower": True,
                }
            )
        notes.append("app_forces (frame B of their node) imported as follower loads in frame A")
    bc = np.asarray(_read(fem, "boundary_conditions"), dtype=np.int64)
    clamped = [ref(int(n)) for n in np.nonzero(bc == 1)[0]]
    if _free_flying(cfg):
        notes.append(
            f"boundary_conditions: node {[int(n) for n in np.nonzero(bc == 1)[0]]} is "
            "the reference node of a free-flying aircraft (free-free model, no clamp)"
        )
        clamped = []
    return lumped, loads, clamped


# ---------------------------------------------------------------------------------------------
# lifting surfaces


def _along_chain(values: NDArray, conn: NDArray, chain: list[int], what: str, notes) -> list:
    """Per-element node values ([end0, end1, mid], as conn) as one value per chain node, each
    from the node's first element, as SHARPy takes it (its node_master_elem); a disagreement
    between the elements sharing a node is noted."""
    first: dict[int, float] = {}
    clash = []
    for e in range(len(conn)):
        for j in range(3):
            node, v = int(conn[e, j]), float(values[e, j])
            if node not in first:
                first[node] = v
            elif abs(first[node] - v) > 1e-12 * max(1.0, abs(v)):
                clash.append(e)
    if clash:
        notes.append(
            f"aero.h5:{what}: elements {sorted(set(clash))[:4]}... disagree with the "
            "element before at a shared node; the node's first element's value is used"
        )
    return [first[n] for n in chain]


def _camber(aero, ids: set[int], notes: list[str]) -> list[float] | None:
    """A NACA four-digit mean line equal to (or fitted to) the airfoils' camber lines."""
    cambers = []
    for i in sorted(ids):
        z = np.asarray(_read(aero, f"airfoils/{i}"), float)
        cambers.append((float(z[:, 1].max()), float(z[np.argmax(z[:, 1]), 0])))
    if all(c == 0.0 for c, _ in cambers):
        return None
    c, p = max(cambers)
    notes.append(
        f"airfoils {sorted(ids)}: camber lines approximated by the NACA mean line with "
        f"max camber {c:.4g} at {p:.3g} chord"
    )
    return [c, p]


def _surfaces(aero, conn, beams, beam_elems, notes) -> list[dict]:
    surf_of = np.asarray(_read(aero, "surface_distribution"), dtype=np.int64)
    surface_m = np.atleast_1d(_read(aero, "surface_m")).astype(int)
    dist = _read(aero, "m_distribution")
    dist = dist.decode() if isinstance(dist, bytes) else str(dist)
    spacing = {"uniform": "uniform", "1-cos": "cosine"}.get(dist.strip().lower())
    if spacing is None:
        raise CaseError("aero.h5:m_distribution", dist, "'uniform' or '1-cos'")
    chord = np.asarray(_read(aero, "chord"), float)
    ea = np.asarray(_read(aero, "elastic_axis"), float)
    twist = np.asarray(_read(aero, "twist"), float)
    airfoil = np.asarray(_read(aero, "airfoil_distribution"), dtype=np.int64)
    cs = _read(aero, "control_surface", required=False)
    cs = np.full(chord.shape, -1) if cs is None else np.asarray(cs, dtype=np.int64)
    aero_node = np.asarray(_read(aero, "aero_node"), bool)
    out = []
    for b in beams:
        chain, elems, refine = beam_elems[b["name"]]
        ids = set(surf_of[elems].tolist())
        if ids == {-1}:
            continue
        if len(ids) != 1 or -1 in ids:
            raise CaseError(
                f"aero.h5:surface_distribution[{elems}]",
                surf_of[elems].tolist(),
                "one surface id per beam (split the beam where it changes)",
            )
        sid = ids.pop()
        if not aero_node[chain].all():
            raise CaseError(
                f"aero.h5:aero_node[{chain}]",
                aero_node[chain].tolist(),
                "true at every node of a beam carrying a surface",
            )
        m = int(surface_m[sid])
        chords = _refined(_along_chain(chord, conn, chain, "chord", notes), refine)
        axes = _refined(_along_chain(ea, conn, chain, "elastic_axis", notes), refine)
        surf: dict[str, Any] = {
            "beam": b["name"],
            "name": f"surface{sid}",
            "chord_root": chords[0],
            "elastic_axis": axes[0],
            "chords": chords,
            "elastic_axes": axes,
            "m_chordwise": m,
            "chordwise_spacing": spacing,
        }
        tw = _refined(_along_chain(twist, conn, chain, "twist", notes), refine)
        if any(tw):
            surf["twists_deg"] = np.degrees(tw).tolist()
        camber = _camber(aero, set(airfoil[elems].ravel().tolist()), notes)
        if camber is not None:
            surf["camber"] = camber
        flaps = _control_surfaces(aero, cs, elems, m, b["name"], notes)
        for flap in flaps:
            flap["first_station"] *= refine
            flap["last_station"] *= refine
        if flaps:
            surf["control_surfaces"] = flaps
        out.append(surf)
    return out


def _control_surfaces(aero, cs: NDArray, elems: list[int], m: int, beam: str, notes) -> list:
    """Flaps over the elements marked in control_surface: stations 2j .. 2j' + 2 of the beam."""
    flaps = []
    kind = np.atleast_1d(_read(aero, "control_surface_type", required=False))
    defl = np.atleast_1d(_read(aero, "control_surface_deflection", required=False))
    for k in sorted(set(cs[elems].ravel().tolist()) - {-1}):
        marked = [j for j, e in enumerate(elems) if np.any(cs[e] == k)]
        if marked != list(range(marked[0], marked[-1] + 1)):
            raise CaseError(
                f"aero.h5:control_surface[{elems}]",
                cs[elems].tolist(),
                f"control surface {k} on consecutive elements of {beam}",
            )
        n_panels = int(np.atleast_1d(_read(aero, "control_surface_chord"))[k])
        if kind.size > k and int(kind[k]) != 0:
            raise CaseError(
                f"aero.h5:control_surface_type[{k}]",
                int(kind[k]),
                "0 (a static deflection; dynamic/controlled types are not imported)",
            )
        if not 0 < n_panels < m:
            raise CaseError(f"aero.h5:control_surface_chord[{k}]", n_panels, f"1..{m - 1} panels")
        flaps.append(
            {
                "name": f"cs{k}_{beam}",
                "first_station": 2 * marked[0],
                "last_station": 2 * marked[-1] + 2,
                "hinge_chord": 1.0 - n_panels / m,
            }
        )
        if defl.size > k and defl[k] != 0:
            notes.append(
                f"control_surface_deflection[{k}] = {np.degrees(defl[k]):.4g} deg is "
                f"not part of the case: pass it to the analysis (cs{k}_{beam})"
            )
    if flaps:
        notes.append(
            f"{beam} control surfaces: hinge at 1 - control_surface_chord/M of the "
            "chord; control_surface_hinge_coord not imported"
        )
    return flaps


# ---------------------------------------------------------------------------------------------
# public


def import_case(
    path: str | os.PathLike[str], name: str | None = None, refine: int = 2
) -> ImportedCase:
    """The case document of a SHARPy case, with the notes of what was approximated.

    Each three-noded element becomes ``2 refine`` two-noded elements (``refine`` 1 keeps
    SHARPy's nodes and only those; linear elements need about twice as many nodes as SHARPy's
    quadratic ones for the same accuracy of the higher bending modes: docs/import.md)."""
    checks.at_least("refine", refine, 1, "elements per half of a three-noded element")
    import h5py

    fem_path, aero_path, cfg_path = case_files(path)
    cfg = read_config(cfg_path)
    notes: list[str] = []
    with h5py.File(fem_path, "r") as fem:
        beams, node_ref, beam_elems = _beams(fem, notes, refine)
        conn = np.asarray(_read(fem, "connectivities"), dtype=np.int64)
        frames = _node_frames(beams)
        lumped, loads, clamped = _masses_loads_bcs(fem, cfg, node_ref, frames, notes)
    with h5py.File(aero_path, "r") as aero:
        surfaces = _surfaces(aero, conn, beams, beam_elems, notes)
    notes.append("three-noded elements split at their mid node into two two-noded elements")
    doc: dict[str, Any] = {
        "name": name or fem_path.name[: -len(".fem.h5")],
        "description": f"imported from SHARPy {fem_path.name}",
        "beams": beams,
    }
    parts = {"lumped_masses": lumped, "clamped": clamped, "loads": loads, "surfaces": surfaces}
    doc.update({key: value for key, value in parts.items() if value})
    notes = list(dict.fromkeys(notes))
    return ImportedCase(doc, str(fem_path), tuple(notes), flight_condition(cfg))


def read_case(path: str | os.PathLike[str], name: str | None = None, refine: int = 2) -> Aircraft:
    """The Aircraft of a SHARPy case (folder holding ``<case>.fem.h5``, or the case prefix)."""
    return import_case(path, name, refine).aircraft()
