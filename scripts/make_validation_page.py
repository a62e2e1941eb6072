"""Generate docs/validation.md from the validation tests.

    python scripts/make_validation_page.py [--out docs/validation.md] [--no-pytest] [--quick]
                                           [--junit validation.xml]

Two sources, both the tests' own:

1. **Numbers.** Every row is recomputed here with the reference tables, meshes and helper
   functions *imported from the test modules* in tests/validation (``TABLE2_BEAM``,
   ``TABLE5_RIGID``, ``ELASTICA``, ``cl_alpha``, ``harmonic``, ``_run``, ...), so a change of a
   reference value, a mesh or a helper in a test changes the page on the next generation. The
   tolerances are those the tests assert (written next to each group below, with the test that
   asserts them).
2. **Outcomes.** ``pytest tests/validation`` is run with ``--junitxml`` and each group shows the
   outcome of its test function(s) (all parametrisations): the page says "passed" only if the
   test passed in that run. ``--no-pytest`` skips the run (the column then says "not run").

``--check PAGE`` (what ``.ci/run`` does after the test suite, reading that run's junit XML
with ``--junit``) compares PAGE, the committed docs/validation.md, with the regenerated one in
the compared numbers (headings and table rows, to CHECK_RTOL; dates, commit, timings and
outcomes change per run) and exits 1 naming the lines that differ: the committed page cannot
go stale without CI failing.

``--quick`` leaves out the groups that take minutes (divergence at the converged mesh);
``--junit FILE`` keeps the junit XML of the test run (or reads it, if the file exists). The
whole generation takes about 10 minutes on 2 cores (the test run 7, the numbers 2-3).
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
VALIDATION = ROOT / "tests" / "validation"
sys.path.insert(0, str(VALIDATION))


@dataclass
class Row:
    """One compared number: flexwing's value, the reference and the signed error."""

    quantity: str
    flexwing: float
    reference: float
    error: float  # relative (value / reference - 1) unless ``absolute``
    within: bool
    absolute: bool = False
    unit: str = ""


@dataclass
class Group:
    """A benchmark: its rows, the tolerance the tests assert, the source and the tests."""

    id: str
    title: str
    source: str
    tolerance: str
    tests: list[str]  # "module.py::function" (every parametrisation)
    rows: list[Row] = field(default_factory=list)
    note: str = ""
    seconds: float = 0.0


def rel(quantity: str, value: float, ref: float, tol: float, unit: str = "") -> Row:
    err = value / ref - 1
    return Row(quantity, float(value), float(ref), float(err), bool(abs(err) < tol), unit=unit)


def absolute(quantity: str, value: float, ref: float, tol: float, unit: str = "") -> Row:
    err = value - ref
    return Row(quantity, float(value), float(ref), float(err), bool(abs(err) < tol), True, unit)


# --------------------------------------------------------------------------------------------
# the benchmarks (each imports its test module)


def beam_b1() -> Group:
    import test_beam_benchmarks as t

    g = Group(
        "B1",
        "Cantilever under a tip moment M = lam pi EI / L (exact arc), 40 elements",
        "exact solution (docs/references.md B1)",
        "tip position error < 1e-3 L",
        ["test_beam_benchmarks.py::test_tip_moment_arc_within_0p1_percent_at_40_elements"],
    )
    for lam in (0.5, 1.0, 2.0):
        g.rows.append(
            absolute(f"lam = {lam}: |tip error| / L", t._tip_moment_error(lam, 40), 0, 1e-3)
        )
    return g


def beam_b2() -> Group:
    import test_beam_benchmarks as t

    from flexwing.model import NodalLoad
    from flexwing.structure.static import solve_static

    g = Group(
        "B2",
        "Elastica: cantilever under a dead tip load P = lam EI / L^2, 40 elements",
        "Mattiasson (1981)",
        "0.1 % on v/L, (L - x)/L and the tip rotation",
        ["test_beam_benchmarks.py::test_elastica_within_0p1_percent"],
    )
    n = 40
    for lam in sorted(t.ELASTICA):
        load = NodalLoad(n, force_A=np.array([0.0, 0.0, -float(lam)]))
        r = solve_static(t._cantilever(n, load))
        v_ref, short_ref, rot_ref = t.ELASTICA[lam]
        u = r.displacement_A[-1]
        g.rows.append(rel(f"lam = {lam}: v/L", -u[2], v_ref, 1e-3))
        g.rows.append(rel(f"lam = {lam}: (L - x)/L", -u[0], short_ref, 1e-3))
        rot = np.linalg.norm(r.rotation_crv[-1])
        g.rows.append(rel(f"lam = {lam}: tip rotation", rot, rot_ref, 1e-3, "rad"))
    return g


def beam_b3() -> Group:
    import test_beam_benchmarks as t

    from flexwing.structure.static import solve_static

    g = Group(
        "B3",
        "45-degree bend under a tip load (Bathe & Bolourchi 1979), 32 elements",
        "Simo & Vu-Quoc (1986): 8-element values at 300/450/600 N, 32-element value at 600 N",
        "1 % on each tip coordinate",
        ["test_beam_benchmarks.py::test_45_degree_bend_within_1_percent"],
    )
    cases = [(300.0, (58.84, 22.33, 40.08)), (450.0, (52.32, 18.62, 48.39))]
    cases += [(600.0, (47.23, 15.79, 53.37)), (600.0, (46.90, 15.56, 53.60))]
    for P, ref in cases:
        tip = solve_static(t._bend(32, P)).state.pos_A[-1]
        for axis, v, r in zip("xyz", tip, ref, strict=True):
            g.rows.append(rel(f"P = {P:g} N: tip {axis}", v, r, 0.01, "m"))
    g.note = "The parametrisation of the test is copied here (it is not a module-level table)."
    return g


def beam_b4() -> Group:
    import test_beam_dynamics as t

    from flexwing.structure.body_frame import simulate_structure

    g = Group(
        "B4",
        "Right-angle elbow cantilever, out-of-plane hat load, 10 + 10 elements, dt = 0.05 s",
        "Simo & Vu-Quoc (1988)",
        "2 % on each extremum and on its time",
        ["test_beam_dynamics.py::test_elbow_cantilever_extrema"],
    )
    run = simulate_structure(
        t.elbow(10),
        30.0,
        0.05,
        load_history=t.hat,
        alpha=0.0,
        monitor_nodes={"tip": 20, "elbow": 10},
        progress=False,
    )  # fmt: skip  (the settings of the test's module fixture)
    for monitor, kind, value, when in t.B4:
        z = run.displacements[monitor][:, 2]
        k = int(np.argmax(z) if kind == "max" else np.argmin(z))
        g.rows.append(rel(f"{monitor} z {kind}", z[k], value, 0.02, "m"))
        g.rows.append(rel(f"{monitor} z {kind}: time", run.time_s[k], when, 0.02, "s"))
    return g


def beam_b5() -> Group:
    import test_beam_dynamics as t

    from flexwing.structure.body_frame import initial_from_inertial, simulate_free_flight

    g = Group(
        "B5",
        "Free flight with no external force, 1000 steps at dt = T1/40, zero numerical damping: "
        "drifts (relative) of the paper's moving body-frame formulation (structure/body_frame.py)",
        "exact conservation (docs/references.md B5)",
        "linear momentum 1e-8, angular momentum and energy 1e-4 (the inertial-frame integrator's "
        "energy drift, 1.05e-4, is an xfail of test_free_flight_energy_1000_steps)",
        ["test_beam_dynamics.py::test_body_frame_free_flight_1000_steps"],
    )
    beam = t.free_beam(10)  # the settings of the test's fixtures free_setup, body_frame_1000
    y0, period = t.spin_and_vibration(beam)
    r = simulate_free_flight(beam, 25 * period, period / 40, initial_from_inertial(beam, y0))
    dP, dL, dE = t.drifts(r)
    for name, value, tol in (("linear momentum", dP, 1e-8), ("angular momentum", dL, 1e-4),
                             ("energy", dE, 1e-4)):  # fmt: skip
        g.rows.append(absolute(f"{name} drift", value, 0.0, tol))
    return g


def rd_modes() -> Group:
    import test_ricketts_doggett_modes as t

    from flexwing.cases import ricketts_doggett
    from flexwing.structure.modal import modal_analysis

    g = Group(
        "A1-modes",
        "Ricketts & Doggett wings: first three natural frequencies (default 20-element beam)",
        "Ricketts & Doggett (1980), Table 2, beam column",
        "1 % on f1, f2, f3",
        ["test_ricketts_doggett_modes.py::test_cli_modes_match_table2_beam_column"],
    )
    for sweep in sorted(t.TABLE2_BEAM, reverse=True):
        f = modal_analysis(ricketts_doggett(sweep).structure, n_modes=3).frequencies_hz
        for k, (v, r) in enumerate(zip(f, t.TABLE2_BEAM[sweep], strict=True)):
            g.rows.append(rel(f"sweep {sweep:g} deg: f{k + 1}", v, r, 0.01, "Hz"))
    return g


def rd_divergence() -> Group:
    import test_rd_divergence as t

    from flexwing.analysis.divergence import divergence
    from flexwing.cases import ricketts_doggett

    g = Group(
        "A1-divergence",
        "Ricketts & Doggett wings: divergence dynamic pressure, rho = 1 kg/m3, converged mesh",
        "no published table: Divergence-Index projection of nonlinear static solutions against "
        "the linear eigenvalue of K_s - q K_a (Simpson & Palacios 2015, Fig. 3 range 0-10 kPa)",
        "3 % between the two; q_D falls with forward sweep; 5-10 kPa at 0 deg",
        [
            "test_rd_divergence.py::test_di_and_linear_agree_and_fall_with_forward_sweep",
            "test_rd_divergence.py::test_minus_15_deg_quick",
            "test_rd_divergence.py::test_mesh_convergence",
        ],
    )
    for sw in t.SWEEPS:
        r = divergence(ricketts_doggett(sw, **t.MESH))
        g.rows.append(
            rel(f"sweep {sw:g} deg: q_D DI vs linear", r.q_divergence_pa,
                r.q_divergence_linear_pa, 0.03, "Pa")
        )  # fmt: skip
    g.note = "The reference column is flexwing's own linear eigenvalue: a consistency check."
    return g


def rd_flutter() -> Group:
    import test_rd_flutter as t

    g = Group(
        "A1-flutter",
        "Ricketts & Doggett wings: flutter, rho = 1 kg/m3, wall image, 40 elements x 16 rings",
        "Ricketts & Doggett (1980), Table 3",
        "5 % on speed and frequency",
        [
            "test_rd_flutter.py::test_rd_0deg_classical_flutter_is_table3",
            "test_rd_flutter.py::test_rd_forward_swept_flutter_is_table3",
        ],
    )
    for sweep, V_ref, f_ref in [(0.0, 109.5, 28.6), (-7.5, 71.0, 46.5), (-20.0, 78.0, 42.3)]:
        r = t._run(sweep)
        if sweep == 0.0:
            c = t._classical(r)
            V, f, what = c.speed_ms, c.frequency_hz, "classical (1st bending / 1st torsion)"
        else:
            V, f, what = r.flutter_speed_ms, r.flutter_frequency_hz, "onset"
        g.rows.append(rel(f"sweep {sweep:g} deg: {what} speed", V, V_ref, 0.05, "m/s"))
        g.rows.append(rel(f"sweep {sweep:g} deg: frequency", f, f_ref, 0.05, "Hz"))
    g.note = (
        "At 0 deg flexwing first finds a weak torsion hump mode near 72 m/s / 47 Hz "
        "(test_rd_0deg_hump_mode_reported_first); Table 3's value is the classical crossing. "
        "The reference speeds and frequencies are the test's parametrisation, copied here."
    )
    return g


def sfw_rigid() -> Group:
    import test_sfw_structure as t

    from flexwing.cases import sfw
    from flexwing.structure.mass import mass_properties

    g = Group(
        "A2-rigid",
        "Swept Flying Wing: rigid-body properties (reconstructed geometry)",
        "Table 5 of the SFW paper (docs/references.md A2); CoG and I_pitch were fitted by the "
        "reconstruction (docs/sfw-reconstruction.md, scripts/sfw_reconstruction.py), so m, "
        "I_roll and I_yaw are the checks",
        "m 0.1 %, CoG 1 % of the root chord (absolute), inertias 3 %",
        ["test_sfw_structure.py::test_rigid_body_properties_match_table5"],
    )
    for x in sorted(t.TABLE5_RIGID):
        p = mass_properties(sfw(mass_span_fraction=x)).to_dict()
        m, cg, Ir, Ip, Iy = t.TABLE5_RIGID[x]
        g.rows.append(rel(f"masses at {x:g}: m", p["mass_kg"], m, 1e-3, "kg"))
        g.rows.append(absolute(f"masses at {x:g}: CoG", p["cg_percent_root_chord"], cg, 1.0, "%c"))
        for name, key, ref in (("I_roll", "I_roll_kgm2", Ir), ("I_pitch", "I_pitch_kgm2", Ip)):
            g.rows.append(rel(f"masses at {x:g}: {name}", p[key], ref, 0.03, "kg m2"))
        g.rows.append(rel(f"masses at {x:g}: I_yaw", p["I_yaw_kgm2"], Iy, 0.03, "kg m2"))
    return g


def sfw_modes() -> Group:
    import test_sfw_structure as t

    from flexwing.analysis.modes import name_modes
    from flexwing.cases import sfw
    from flexwing.structure.modal import modal_analysis

    g = Group(
        "A2-modes",
        "Swept Flying Wing: free-free elastic frequencies (reconstructed geometry)",
        "Table 5 of the SFW paper (docs/references.md A2)",
        "5 % (masses at 0.1), 8 % (0.2, 0.3); the test xfails, with the errors, beyond",
        ["test_sfw_structure.py::test_elastic_frequencies_match_table5"],
    )
    for x in sorted(t.TABLE5_FREQ):
        tol = 0.05 if x == 0.1 else 0.08
        a = sfw(mass_span_fraction=x)
        res = modal_analysis(a.structure, n_modes=8)
        names = name_modes(a.structure, res)[6:]
        for k, (v, r) in enumerate(zip(res.elastic_frequencies_hz, t.TABLE5_FREQ[x], strict=True)):
            g.rows.append(rel(f"masses at {x:g}: mode {k + 1} ({names[k]})", v, r, tol, "Hz"))
    return g


def sfw_stability() -> Group:
    import test_sfw_bff as t

    g = Group(
        "A2-stability",
        "Swept Flying Wing: body-freedom flutter and the second (antisymmetric) instability, "
        "linearised about the trim at every speed",
        "the SFW paper, section IV.B (docs/references.md A2)",
        "10 % on speeds (and frequencies of the second instability)",
        [
            "test_sfw_bff.py::test_body_freedom_flutter_speed",
            "test_sfw_bff.py::test_second_instability",
            "test_sfw_bff.py::test_second_instability_on_12_chordwise_panels",
        ],
    )
    for x in sorted(t.BFF_REF_MS):
        bff = t._bff(t._study(x, t.BFF_SPEEDS[x]))
        g.rows.append(rel(f"masses at {x:g}: BFF onset (10 x 4 mesh)", bff.speed_ms,
                          t.BFF_REF_MS[x], 0.10, "m/s"))  # fmt: skip
    for x, (V_ref, f_ref) in sorted(t.SECOND_REF.items()):
        second = t._second(t._study(x, t.SECOND_WINDOWS[x], mesh=t.CHORDWISE))
        g.rows.append(rel(f"masses at {x:g}: second instability (10 x 8 mesh), speed",
                          second.speed_ms, V_ref, 0.10, "m/s"))  # fmt: skip
        g.rows.append(rel(f"masses at {x:g}: second instability, frequency",
                          second.frequency_hz, f_ref, 0.10, "Hz"))  # fmt: skip
    V_ref, f_ref = t.SECOND_REF[0.2]
    second = t._second(t._study(0.2, t.FINE_WINDOW, mesh=t.FINE_CHORDWISE))
    g.rows.append(rel("masses at 0.2: second instability (10 x 12 mesh), speed",
                      second.speed_ms, V_ref, 0.10, "m/s"))  # fmt: skip
    g.rows.append(rel("masses at 0.2: second instability (10 x 12 mesh), frequency",
                      second.frequency_hz, f_ref, 0.10, "Hz"))  # fmt: skip
    g.note = "The second instability needs the chord resolved (see the test module)."
    return g


def uvlm_c1() -> Group:
    import test_uvlm_steady as t

    g = Group(
        "C1",
        "Steady lift slope of flat rectangular wings, 16 x 80 lattice",
        "converged VLM row of docs/references.md C1 (32 x 160)",
        "1 %",
        ["test_uvlm_steady.py::test_lift_slope_within_one_percent_of_converged_vlm"],
    )
    for AR in sorted(t.C1_VLM):
        cla = t.cl_alpha(AR, 16, 80)[0]
        g.rows.append(rel(f"AR = {AR}: CL_alpha", cla, t.C1_VLM[AR], 0.01, "1/rad"))
    return g


def uvlm_c2() -> Group:
    import test_uvlm_unsteady as t

    g = Group(
        "C2",
        "Harmonic pitch and plunge of an AR = 1e4 wing: lift amplitude and phase",
        "Theodorsen (docs/references.md C2)",
        "3 % on the amplitude, 3 deg on the phase",
        ["test_uvlm_unsteady.py::test_theodorsen_harmonic_pitch_and_plunge"],
    )
    for k in sorted(t.PANELS):
        for kind in ("pitch", "plunge"):
            measured, ref = t.harmonic(kind, k, m=t.PANELS[k], periods=3 if k < 0.2 else 4)
            g.rows.append(rel(f"{kind}, k = {k}: |CL|", abs(measured), abs(ref), 0.03))
            phase = float(np.degrees(np.angle(measured / ref)))
            g.rows.append(absolute(f"{kind}, k = {k}: phase", phase, 0.0, 3.0, "deg"))
    g.note = "Phase: flexwing's phase minus Theodorsen's."
    return g


def uvlm_c3() -> Group:
    import test_uvlm_unsteady as t

    from flexwing.aero.gust import sharp_edged_gust

    g = Group(
        "C3",
        "Indicial lift of an AR = 1e4 wing: sudden incidence and sharp-edged gust, M = 16",
        "Wagner phi(s) and Kuessner psi(s) (docs/references.md C3)",
        "Wagner 2 % for s >= 2; Kuessner 3 % for s > 2 (rows outside the band are shown)",
        [
            "test_uvlm_unsteady.py::test_wagner_sudden_change_of_incidence",
            "test_uvlm_unsteady.py::test_kuessner_sharp_edged_gust",
        ],
    )
    a0 = np.radians(1.0)

    def step_flow(p, time_s):  # the flow of test_wagner_sudden_change_of_incidence
        v = np.zeros_like(p)
        v[:, 0] = t.U
        v[:, 2] = t.U * np.tan(a0) if time_s > 0 else 0.0
        return v

    h = t.indicial(step_flow)
    wagner = np.interp(t.S_TABLE, h[:, 0], h[:, 1]) / (2 * np.pi * a0)
    for s, v, r in zip(t.S_TABLE, wagner, t.WAGNER, strict=True):
        tol = 0.02 if s >= 2 else np.inf
        g.rows.append(rel(f"Wagner, s = {s:g}", v, r, tol))
    w0 = 0.01 * t.U
    h = t.indicial(sharp_edged_gust((t.U, 0, 0), w0))
    kuessner = np.interp(t.S_TABLE, h[:, 0], h[:, 1]) / (2 * np.pi * w0 / t.U)
    for s, v, r in zip(t.S_TABLE, kuessner, t.KUESSNER, strict=True):
        tol = 0.03 if s > 2 else np.inf
        g.rows.append(rel(f"Kuessner, s = {s:g}", v, r, tol))
    g.note = "Points before the tolerance band (s < 2) are listed for information, not checked."
    return g


GROUPS: list[Callable[[], Group]] = [
    beam_b1,
    beam_b2,
    beam_b3,
    beam_b4,
    beam_b5,
    rd_modes,
    rd_divergence,
    rd_flutter,
    sfw_rigid,
    sfw_modes,
    sfw_stability,
    uvlm_c1,
    uvlm_c2,
    uvlm_c3,
]
SLOW = {rd_divergence, sfw_stability, beam_b5}


# --------------------------------------------------------------------------------------------
# test outcomes


def run_pytest(junit: Path | None = None) -> dict[str, list[str]]:
    """Outcome of every test case of tests/validation: 'module.py::function' -> outcomes.

    With ``junit`` an existing junit XML file of such a run is read instead (a new run writes
    it there when it does not exist)."""
    if junit is not None and junit.exists():
        return read_junit(junit)
    with tempfile.TemporaryDirectory() as tmp:
        xml = junit if junit is not None else Path(tmp) / "validation.xml"
        cmd = [sys.executable, "-m", "pytest", str(VALIDATION), "-q", "-p", "no:cacheprovider"]
        subprocess.run([*cmd, f"--junitxml={xml}"], cwd=ROOT, check=False)
        return read_junit(xml)


def read_junit(path: Path) -> dict[str, list[str]]:
    """'module.py::function' -> the outcome of each of its test cases in a junit XML file (of
    tests/validation, or of the whole suite: only the validation modules are kept)."""
    tree = ET.parse(path)
    outcomes: dict[str, list[str]] = {}
    for case in tree.iter("testcase"):
        module = case.get("classname", "").split(".")[-1] + ".py"
        if not _is_validation(case.get("classname", ""), module):
            continue
        function = case.get("name", "").split("[")[0]
        outcome = "passed"
        for child in case:
            if child.tag in ("failure", "error"):
                outcome = "failed"
            elif child.tag == "skipped":
                kind = child.get("type", "")
                outcome = (
                    "xfailed"
                    if "xfail" in kind or "xfail" in child.get("message", "")
                    else "skipped"
                )
        outcomes.setdefault(f"{module}::{function}", []).append(outcome)
    return outcomes


def _is_validation(classname: str, module: str) -> bool:
    """A test case of tests/validation (a junit file of the whole suite has the others too)."""
    return "validation" in classname.split(".")[:-1] and (VALIDATION / module).exists()


def outcome_text(tests: Iterable[str], outcomes: dict[str, list[str]] | None) -> str:
    if outcomes is None:
        return "not run"
    parts = []
    for test in tests:
        got = outcomes.get(test)
        if not got:
            parts.append(f"`{test}`: not found")
            continue
        counts = {o: got.count(o) for o in dict.fromkeys(got)}
        parts.append(f"`{test}`: " + ", ".join(f"{n} {o}" for o, n in counts.items()))
    return "; ".join(parts)


# --------------------------------------------------------------------------------------------
# the page


def fmt(x: float) -> str:
    return f"{x:.6g}" if np.isfinite(x) else str(x)


def group_markdown(g: Group, outcomes: dict[str, list[str]] | None) -> list[str]:
    lines = [f'<a id="{g.id.lower()}"></a>', "", f"## {g.id}: {g.title}", ""]
    lines.append(f"- Reference: {g.source}")
    lines.append(f"- Tolerance (asserted by the tests): {g.tolerance}")
    lines.append(f"- Tests: {outcome_text(g.tests, outcomes)}")
    if g.note:
        lines.append(f"- Note: {g.note}")
    lines += [
        "",
        "| quantity | flexwing | reference | error | within |",
        "|---|---:|---:|---:|:-:|",
    ]
    for r in g.rows:
        unit = f" {r.unit}" if r.unit else ""
        err = f"{r.error:+.3g}{unit}" if r.absolute else f"{100 * r.error:+.2f} %"
        mark = "yes" if r.within else "**no**"
        value, ref = f"{fmt(r.flexwing)}{unit}", f"{fmt(r.reference)}{unit}"
        quantity = r.quantity.replace("|", "\\|")  # a literal bar inside a table cell
        lines.append(f"| {quantity} | {value} | {ref} | {err} | {mark} |")
    lines += ["", f"<sub>computed in {g.seconds:.1f} s</sub>", ""]
    return lines


def page(groups: list[Group], outcomes: dict[str, list[str]] | None, skipped: list[str]) -> str:
    import flexwing

    now = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    n_rows = sum(len(g.rows) for g in groups)
    n_out = sum(not r.within for g in groups for r in g.rows)
    lines = [
        "# Validation",
        "",
        "<!-- generated by scripts/make_validation_page.py: do not edit by hand -->",
        "",
        f"Generated {now} from commit `{commit}` (flexwing {flexwing.__version__}, Python "
        f"{platform.python_version()}) by `python scripts/make_validation_page.py`.",
        "",
        "How this page is made, so that it cannot drift from the tests: every number below is "
        "recomputed by the script with the reference tables, meshes and helper functions "
        "imported from the validation test modules (tests/validation); the *Tests* line of each "
        "benchmark is the outcome of those test functions in a `pytest tests/validation` run "
        "made by the same script (junit XML). A reference value or mesh changed in a test "
        "changes this page on the next generation. Where a reference is a test's "
        "parametrisation rather than a module-level table, the script carries a copy (said so "
        "in the note).",
        "",
        f"{n_rows} compared numbers, {n_out} outside the tolerance "
        "(see each benchmark: a row outside it corresponds to an xfail or a point outside the "
        "checked band).",
        "",
    ]
    if skipped:
        lines += [f"Left out of this generation (--quick): {', '.join(skipped)}.", ""]
    lines += ["| benchmark | rows | within tolerance | tests |", "|---|---:|---:|---|"]
    for g in groups:
        within = sum(r.within for r in g.rows)
        short = outcome_text(g.tests, outcomes).replace("`", "")
        lines.append(f"| [{g.id}](#{g.id.lower()}) | {len(g.rows)} | {within} | {short} |")
    lines.append("")
    for g in groups:
        lines += group_markdown(g, outcomes)
    if outcomes is not None:
        others = sorted(k for k in outcomes if not any(k in g.tests for g in groups))
        lines += ["## Other validation tests", "", "Checked by the tests, not tabulated here:", ""]
        for k in others:
            got = outcomes[k]
            counts = ", ".join(f"{got.count(o)} {o}" for o in dict.fromkeys(got))
            lines.append(f"- `{k}`: {counts}")
        lines.append("")
    return "\n".join(lines)


NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")
CHECK_RTOL = 1e-3  # the page prints 6 digits; BLAS and platform may move the last ones
PERCENT_CELL = re.compile(r"^\s*[-+]?\d+(?:\.\d*)? %\s*$")
CHECK_ATOL = 1e-9  # round-off rows (a drift, an error against an exact 0) are zero below it


def compared_rows(text: str) -> list[str]:
    """The lines of a page that carry the compared numbers: the benchmark headings and their
    table rows (not the date, commit, timings or test outcomes, which change per run)."""
    keep, in_table = [], False
    for line in text.splitlines():
        if line.startswith("## "):
            keep.append(line)
        in_table = line.startswith("| quantity |") or (in_table and line.startswith("|"))
        if in_table:
            keep.append(line)
    return keep


def same_numbers(a: str, b: str) -> bool:
    """Two lines equal in their words and in their numbers, within CHECK_RTOL or one unit of
    the last printed digit (a value a hair from a rounding boundary may print either way)."""
    if NUMBER.sub("#", a) != NUMBER.sub("#", b):
        return False
    for cell_a, cell_b in zip(a.split("|"), b.split("|"), strict=True):
        pairs = zip(NUMBER.findall(cell_a), NUMBER.findall(cell_b), strict=True)
        points = PERCENT_CELL.match(cell_a) is not None  # an error column, in % of the reference
        for x, y in pairs:
            tol = _tolerance(x, y)
            if points:  # CHECK_RTOL of the value moves its error by 100 CHECK_RTOL points
                tol = max(tol, 100 * CHECK_RTOL * (1 + abs(float(x)) / 100) * (1 + 1e-9))
            if abs(float(x) - float(y)) > tol:
                return False
    return True


def _tolerance(x: str, y: str) -> float:
    """CHECK_RTOL of the larger value, one unit of the coarser last printed digit, or
    CHECK_ATOL."""

    def unit(t: str) -> float:
        mantissa, _, exponent = t.lower().partition("e")
        decimals = len(mantissa.partition(".")[2])
        return 10.0 ** (int(exponent or 0) - decimals)

    big = max(abs(float(x)), abs(float(y)))
    return max(CHECK_RTOL * big, unit(x), unit(y), CHECK_ATOL) * (1 + 1e-9)


def stale_lines(committed: str, regenerated: str) -> list[str]:
    """Differences between a committed page and a regenerated one in the compared numbers."""
    old, new = compared_rows(committed), compared_rows(regenerated)
    out = [f"- {a}\n+ {b}" for a, b in zip(old, new, strict=False) if not same_numbers(a, b)]
    if len(old) != len(new):
        out.append(f"{len(old)} compared lines committed, {len(new)} regenerated")
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", default=str(ROOT / "docs" / "validation.md"))
    parser.add_argument("--no-pytest", action="store_true", help="do not run the tests")
    parser.add_argument("--quick", action="store_true", help="leave out the slow groups")
    parser.add_argument(
        "--junit", type=Path, default=None, help="junit XML of the test run: read if it exists"
    )
    parser.add_argument(
        "--check",
        type=Path,
        default=None,
        help="fail (exit 1) when this committed page's numbers differ from the regenerated ones",
    )
    args = parser.parse_args()
    outcomes = None if args.no_pytest else run_pytest(args.junit)
    groups, skipped = [], []
    for make in GROUPS:
        if args.quick and make in SLOW:
            skipped.append(make.__name__)
            continue
        t0 = time.perf_counter()
        g = make()
        g.seconds = time.perf_counter() - t0
        within = sum(r.within for r in g.rows)
        print(f"{g.id}: {len(g.rows)} rows, {within} within ({g.seconds:.1f} s)")
        groups.append(g)
    text = page(groups, outcomes, skipped)
    committed = args.check.read_text() if args.check is not None else None
    Path(args.out).write_text(text)
    print(f"wrote {args.out}")
    if committed is not None:
        stale = stale_lines(committed, text)
        if stale:
            print("\n".join(stale))
            sys.exit(
                f"{args.check} is stale ({len(stale)} lines): regenerate it with "
                "`python scripts/make_validation_page.py` and commit it"
            )
        print(f"{args.check}: every compared number equals this run's")


if __name__ == "__main__":
    main()
