"""Stability of a free-flying (free-free) aircraft from the full-order coupled model (Eq. 9):
root loci over speed, body-freedom flutter (paper section IV, Figures 7-8).

Frame and model. The linear model (linear/assemble.py) is written in an inertial, non-rotating
frame translating with the reference speed; the 6 rigid-body modes of the free structure play the
role of the paper's Euler angles and their rates of the body velocities. By default it is
linearised about the trim at every speed (analysis/trimmed.py, one model per speed on shared
coordinates): the deformed lattice with its elevons, the stream at the trim incidence, the
reference-loading terms, the thrust turning with the body and the prestressed tangent, which
together bring in the phugoid and the lateral-directional roots. ``about="undeformed"`` keeps
the single model about the undeformed lattice with zero reference circulation: incidence from
pitch and heave and the pitch damping are in it, so are the short period and body-freedom
flutter, but not the phugoid.

Roots. The eigenvalues of A with a structural part are the roots of the n x n dynamic matrix
T(lambda) (linear/assemble.py), followed by the tracker of the clamped search
(analysis/stability.py): each elastic branch starts from its in-vacuo Newmark root (rho = 0, where
A decouples; the beam's eigenvectors assigned one-to-one to the elastic coordinates) by a
continuation in density at the first speed whose time step resolves it (omega dt <= pi / 2,
analysis/crossings.py), then in speed by Newton with the previous root and vector as the guess,
accepted by MAC, with step halving where Newton fails or the vector jumps. The structural part q of
each root gives the kinetic-energy share of each mode (mass-normalised modes). The eigenvalues of
A are computed only to find the rigid-body roots: at the first speed and wherever a followed rigid
root fails, turns real or complex, meets another root or enters or leaves the reported set
(``_rigid_event``); only those in the disc of the z plane where a rigid root can lie
(``_search_disc``: the watched reduced damping, below RIGID_SEARCH_OMEGA times the first elastic
frequency), by shift-invert Arnoldi (``_nearest_eigenvalues``), every one (dense) when a caller
reports all lightly damped roots (``rigid_share`` below the default); each is then refined by
Newton on T, and between those speeds followed by Newton like the elastic branches. The roots of
a speed are followed as soon as its model is there (a trimmed study's models come from the
workers speed by speed), and the models at the crossings' first probes are built together
(``_prefetch_probes``). Rigid-body roots are those whose
q is mostly rigid (share > 0.5) with a reduced real part |Re lambda| c / 2V below
``RIGID_REDUCED_DAMPING`` (the aerodynamic lag roots of the lattice lie far deeper); the
zero-frequency rigid roots at z = 1 (translations, yaw, path angle, bank: neutrally stable) are
never reported as instabilities: |lambda| below ``NEUTRAL_TOL`` and purely real roots with |Re
lambda| below it are ignored (the SFW keeps nine of them at every speed: the paper's nine
zero-frequency modes). Instabilities are labelled by the kinetic-energy shares of q at the crossing
(rigid shares in CoG coordinates: fore-aft, lateral, heave, roll, pitch, yaw), so that the BFF root
reads "1sfb / rigid heave / rigid pitch" whichever branch (1sfb or short period) carries it after
the coalescence. A branch stable at one grid speed that the tracker cannot follow to the next
(Newton fails, the vector jumps, it turns real or complex: it met another root, as the SFW's BFF
pair meets the phugoid past its crossing) is followed through the interval in
2**SUBDIVISION_LEVELS steps, and a crossing found there reported; where that fails too, the
interval is listed in ``lost_branches`` and the CLI warns ("refine --speeds").
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.sparse.linalg
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from flexwing.analysis.crossings import (
    RESOLVED_OMEGA_DT,
    Crossing,
    StabilityResult,
    find_crossings,
    first_instability,
    mac,
    resolved,
    secant_bracket,
    secant_probes,
    unresolved_summary,
)
from flexwing.analysis.modes import name_modes
from flexwing.analysis.stability import (
    BranchPoint,
    accepted,
    blas_threads,
    continue_branches,
    continue_root,
    model_parameters,
    solve_roots,
    speed_progress,
    time_step,
    track_branches,
)
from flexwing.errors import CaseError
from flexwing.linear.assemble import CoupledModel, coupled_model
from flexwing.linear.beam import newmark_state_space
from flexwing.model.parts import Aircraft
from flexwing.structure.assembly import reference_state
from flexwing.structure.mass import mass_properties
from flexwing.structure.modal import modal_analysis
from flexwing.structure.validity import mode_count_warnings
from flexwing.threads import default_workers

NEUTRAL_TOL = 1e-3  # 1/s: |lambda| below this (or real with |Re| below) is a neutral rigid root
RIGID_REDUCED_DAMPING = 0.3  # |Re lambda| c_root / 2V above this: an aerodynamic lag root
RIGID_SHARE = 0.5
RIGID_NAMES = ("fore-aft", "lateral", "heave", "roll", "pitch", "yaw")
WATCHED_REDUCED_DAMPING = 1.5 * RIGID_REDUCED_DAMPING  # rigid roots followed, to see them enter
REFINE_TOL = 1e-3  # relative: Newton from an eigenvalue of A moving it further ran elsewhere


@dataclass
class Roots:
    """All roots of A at one speed: z, lambda (principal log), dt, and a lazily filled cache of
    structural null vectors q (n,) of T(z) by root index."""

    V: float
    rho: float
    z: NDArray
    dt: float
    q: dict = field(default_factory=dict)
    n_states: int = 0  # the size of A

    @property
    def lam(self) -> NDArray:
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.log(self.z.astype(complex)) / self.dt


@dataclass
class FreeInstability(Crossing):
    """A crossing of a branch into Re lambda > 0 (fields: analysis/crossings.py ``Crossing``),
    with the branch's name and its dominant mode at the crossing."""

    branch_name: str = ""
    mode: str = ""

    def to_dict(self) -> dict:
        return {**super().to_dict(), "mode": self.mode, "branch_name": self.branch_name}


@dataclass
class FreeFlightResult(StabilityResult):
    """Root locus of the tracked structural branches (``eigenvalues`` (n_speeds, n_branches),
    1/s; NaN where a rigid branch is absent) over ``speeds_ms``, every instability and the first
    oscillatory one (the BFF onset for the SFW; fields: analysis/crossings.py
    ``StabilityResult``)."""

    n_neutral: NDArray  # zero-frequency roots ignored at each speed
    lost_branches: list[dict] = field(default_factory=list)  # _lost_branches: name, from/to

    def own_keys(self) -> dict:
        """No divergence, the lowest-speed instability of any kind (crossings.first_instability)
        and the neutral roots and lost branches (crossings.JSON_KEYS)."""
        first = first_instability([i.to_dict() for i in self.instabilities])
        return {
            "divergence_speed_ms": None,
            "divergence_q_pa": None,
            "first_instability_ms": None if first is None else first[0],
            "first_instability": None if first is None else first[1],
            "free_flight": True,
            "n_neutral_roots": self.n_neutral.tolist(),
            "lost_branches": self.lost_branches,
        }


@dataclass
class _Tracker:
    """Model, structural labels and the root computations shared by the tracking steps."""

    model: CoupledModel
    rigid_T: NDArray  # (6, 6): CoG rigid coordinates = rigid_T @ q_rigid
    rigid_w: NDArray  # (6,) kinetic-energy weights m, m, m, Ixx, Iyy, Izz about the CoG
    mode_names: list[str]
    c_ref: float
    n_rigid: int
    rigid_share: float = RIGID_SHARE  # a root no elastic branch carries: followed above this
    omega_rigid_max: float = np.inf  # rad/s: the rigid roots searched below it (_search_disc)
    arnoldi_k: int = 64  # eigenvalues the first search asks for (``krylov_size``)
    last_z: NDArray | None = None  # the eigenvalues the last search found

    def roots(self, V: float, rho: float) -> Roots:
        """The eigenvalues of the full discrete A at (V, rho) where a rigid-body root can be
        (``_search_disc``), by shift-invert Arnoldi (``_nearest_eigenvalues``); every one
        (dense) when the search has no frequency bound (``omega_rigid_max``)."""
        ss = self.model.state_space(V, rho)
        if not np.isfinite(self.omega_rigid_max):
            z = scipy.linalg.eigvals(ss.A, check_finite=False)
        else:
            sigma, radius = _search_disc(ss.dt, V, self.c_ref, self.omega_rigid_max)
            z = _nearest_eigenvalues(ss.A, sigma, radius, self.krylov_size(sigma, radius))
            self.last_z = z
        return Roots(V, rho, z, ss.dt, n_states=ss.A.shape[0])

    def krylov_size(self, sigma: float, radius: float) -> int:
        """Eigenvalues a search in the disc |z - sigma| <= radius asks for: 1.25 times those of
        the last search that lie in this disc, and 4 more (``arnoldi_k`` at the first). Counted
        in z, not lambda: the lattice's aerodynamic roots, most of those found, keep their z
        as the speed changes (lambda dt = lambda ds / V). (SFW: 55 found at 24 m/s, then 20
        where 18 and 16 of the last lie in the disc: 26 and 24 asked for, not the 72 and 29
        that 1.25 times the last count gave; the study's three searches 0.25-0.30 -> 0.17-0.23
        CPU-s.) Too few: the search asks for more."""
        if self.last_z is None:
            return self.arnoldi_k
        inside = int(np.count_nonzero(np.abs(self.last_z - sigma) <= radius))
        return max(ARNOLDI_MIN_K, int(1.25 * inside) + 4)

    def qvec(self, r: Roots, i: int) -> NDArray:
        """Structural null vector of T(z_i) (right singular vector of the least singular value)."""
        if i not in r.q:
            try:
                with np.errstate(all="ignore"):
                    T = self.model.dynamic_matrix(complex(r.z[i]), r.V, r.rho)
            except ZeroDivisionError:  # z = 1 exactly: a neutral rigid root
                T = np.full((1, 1), np.nan)
            if not np.all(np.isfinite(T)):
                q = np.zeros(self.model.n, complex)
            else:
                q = np.linalg.svd(T)[2][-1].conj()
            r.q[i] = q
        return r.q[i]

    def shares(self, q: NDArray) -> NDArray:
        """Kinetic-energy shares: rigid CoG coordinates (6) then elastic modes."""
        nr = self.n_rigid
        rig = self.rigid_w * np.abs(self.rigid_T @ q[:nr]) ** 2 if nr else np.zeros(0)
        rig = rig / max(rig.sum(), 1e-300) * np.sum(np.abs(q[:nr]) ** 2)
        w = np.concatenate([rig, np.abs(q[nr:]) ** 2])
        return w / max(w.sum(), 1e-300)

    def labels(self) -> list[str]:
        rig = [f"rigid {n}" for n in RIGID_NAMES] if self.n_rigid else []
        return rig + self.mode_names

    def mechanism(self, q: NDArray, threshold: float = 0.05) -> tuple[str, str, dict]:
        """(mode, mechanism, shares): the dominant elastic mode (share >= 0.1; else the dominant
        rigid coordinate) and every participant above ``threshold``, elastic first."""
        s = self.shares(q)
        names = self.labels()
        nr = 6 if self.n_rigid else 0
        order = np.argsort(s)[::-1]
        parts = {names[j]: float(s[j]) for j in order if s[j] >= 0.02}
        el = [j for j in order if j >= nr and s[j] >= threshold]
        rig = [j for j in order if j < nr and s[j] >= threshold]
        mode = names[el[0]] if el and s[el[0]] >= 0.1 else names[int(order[0])]
        return mode, " / ".join(names[j] for j in el + rig), parts


def _lightly_damped(tr: _Tracker, V: float, lam: complex, bound: float) -> bool:
    """Upper half plane or real axis, not neutral, reduced real part |Re lambda| c / 2V at most
    ``bound`` (the aerodynamic lag roots of the lattice lie far deeper)."""
    if not np.isfinite(lam) or lam.imag < -1e-9 or _neutral(lam):
        return False
    return bool(abs(lam.real) * tr.c_ref / (2 * V) <= bound)


def _is_rigid(
    tr: _Tracker, V: float, lam: complex, q: NDArray, bound: float = RIGID_REDUCED_DAMPING
) -> bool:
    """A reported rigid-body root: lightly damped and mostly rigid (share > tr.rigid_share)."""
    return _lightly_damped(tr, V, lam, bound) and tr.shares(q)[: tr.n_rigid].sum() > tr.rigid_share


def _rigid_roots(tr: _Tracker, r: Roots, bound: float = RIGID_REDUCED_DAMPING) -> list[int]:
    """Non-neutral rigid-body roots of A (upper half plane and real axis), by index."""
    lam = r.lam
    ok = [int(i) for i in np.where(np.isfinite(lam))[0] if _lightly_damped(tr, r.V, lam[i], bound)]
    return [i for i in ok if _is_rigid(tr, r.V, lam[i], tr.qvec(r, i), bound)]


def _neutral(lam: complex) -> bool:
    """A zero-frequency rigid root: |lambda| < tol, or real with |Re lambda| < tol."""
    return abs(lam) < NEUTRAL_TOL or (abs(lam.imag) < NEUTRAL_TOL and abs(lam.real) < NEUTRAL_TOL)


def _tracker(aircraft: Aircraft, model: CoupledModel, rigid_share: float = RIGID_SHARE) -> _Tracker:
    structure = aircraft.structure
    state = reference_state(structure)
    n_el_kept = model.n - (6 if structure.is_free else 0)
    res = modal_analysis(structure, state, n_el_kept)
    try:
        names = name_modes(structure, res, state)
    except Exception:  # an asymmetric mesh: the modal descriptions
        names = [d.split(" (")[0] for d in res.descriptions]
    nr = res.n_rigid
    mode_names = names[nr:]
    rigid_T, rigid_w = np.zeros((6, 0)), np.zeros(6)
    if nr:
        mp = mass_properties(structure, state)
        pos = state.pos_A - mp.cg_A
        N = structure.n_nodes
        Rcg = np.zeros((N, 6, 6))
        for k in range(3):
            Rcg[:, k, k] = 1.0
            Rcg[:, :3, 3 + k] = np.cross(np.eye(3)[k], pos)
            Rcg[:, 3 + k, 3 + k] = 1.0
        Rcg = Rcg.reshape(6 * N, 6)
        rigid_T = np.linalg.lstsq(Rcg, model.beam.Phi[:, :nr], rcond=None)[0]
        rigid_w = np.concatenate([[mp.mass_kg] * 3, np.diag(mp.inertia_cg_A)])
    c_ref = max(float(np.max(s.chord)) for s in aircraft.surfaces)
    return _Tracker(model, rigid_T, rigid_w, mode_names, c_ref, nr, rigid_share,
                    _omega_rigid_max(res, rigid_share))  # fmt: skip


RIGID_SEARCH_OMEGA = 2.0  # rigid roots searched up to this many times the first elastic
# in-vacuo frequency: the flight-dynamics roots lie below it (SFW 24-142 m/s: at most 0.8 of
# it, the short period near BFF); an elastic-dominated root above it is an elastic branch's


def _omega_rigid_max(res, rigid_share: float) -> float:
    """rad/s: RIGID_SEARCH_OMEGA times the first elastic in-vacuo frequency, where the rigid
    roots are looked for; no bound (every lightly damped root) below the default share."""
    el = res.frequencies_hz[res.n_rigid :]
    if rigid_share < RIGID_SHARE or not len(el):
        return np.inf
    return RIGID_SEARCH_OMEGA * 2 * np.pi * float(np.min(el))


def _search_disc(dt: float, V: float, c_ref: float, omega_max: float) -> tuple[float, float]:
    """(sigma, radius): the disc |z - sigma| <= radius of the z plane (z = exp(lambda dt))
    holding every root a rigid-body root can be: reduced real part |Re lambda| c / 2V at most
    WATCHED_REDUCED_DAMPING and |Im lambda| at most ``omega_max`` (or the Nyquist pi / dt: the
    whole band of the principal log), the image of that rectangle bounded by its edges; sigma on
    the real axis in the middle of its ends (not the neutral z = 1, where A - I is singular)."""
    a = WATCHED_REDUCED_DAMPING * 2 * V / c_ref
    w = min(omega_max, np.pi / dt)
    s = np.linspace(0.0, 1.0, 257)
    edges = np.concatenate([a * (2 * s - 1), a * (2 * s - 1) + 1j * w, -a + 1j * w * s,
                            a + 1j * w * s])  # fmt: skip
    sigma = float(np.cosh(a * dt))  # (exp(-a dt) + exp(a dt)) / 2
    # |exp(lambda dt) - sigma| is largest on the rectangle's boundary (maximum modulus);
    # sampled 256 to a side, 1 % added for what falls between the samples
    return sigma, 1.01 * float(np.max(np.abs(np.exp(edges * dt) - sigma)))


ARNOLDI_MIN_K = 16  # eigenvalues a search asks for at least
ARNOLDI_TOL = 1e-10  # relative: every rigid root found is refined by Newton on T (solve_roots)


def _nearest_eigenvalues(A: NDArray, sigma: float, radius: float, k: int = 64) -> NDArray:
    """Every eigenvalue z of A with |z - sigma| <= radius: shift-invert Arnoldi (ARPACK on
    (A - sigma I)^-1, factorised once, seeded start vector) for the k nearest sigma, k raised
    until the farthest of them lies outside the disc (then all inside are found); dense LAPACK
    once k nears the size of A."""
    n = A.shape[0]
    with warnings.catch_warnings():  # a singular A - sigma I shows in the Ritz values below
        warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
        lu = scipy.linalg.lu_factor(A - sigma * np.eye(n), check_finite=False)
    op = scipy.sparse.linalg.LinearOperator(
        A.shape, matvec=lambda x: scipy.linalg.lu_solve(lu, x, check_finite=False), dtype=float
    )
    v0 = np.random.default_rng(0).standard_normal(n)
    while 2 * k + 1 < n:
        try:
            nu = scipy.sparse.linalg.eigs(op, k, which="LM", return_eigenvectors=False, v0=v0,
                                          ncv=2 * k + 1, tol=ARNOLDI_TOL)  # fmt: skip
        except (scipy.sparse.linalg.ArpackNoConvergence, scipy.sparse.linalg.ArpackError):
            break
        if not np.all(np.isfinite(nu)) or np.any(nu == 0):  # A - sigma I singular: dense
            break
        z = sigma + 1.0 / nu
        inside = np.abs(z - sigma) <= radius
        if not inside.all():
            return _most_unstable_first(z[inside])
        k = int(1.5 * k)
    z = scipy.linalg.eigvals(A, check_finite=False)
    return _most_unstable_first(z[np.abs(z - sigma) <= radius])


def _most_unstable_first(z: NDArray) -> NDArray:
    """z by descending |z| (Re lambda), then Im: the rigid branches' order, and so which of two
    like-named ones is primed, does not depend on the eigensolver's order."""
    return z[np.lexsort((-z.imag, -np.abs(z)))]


def _invacuo(tr: _Tracker, V: float) -> tuple[NDArray, list[NDArray]]:
    """Upper-half-plane in-vacuo Newmark roots of the elastic modes (rho = 0) and their
    structural vectors: the eigenvectors of the beam alone, assigned one-to-one to the elastic
    coordinates they are made of (about a prestressed trim K is not diagonal in the modes)."""
    m = tr.model
    dt = time_step(m, V)
    n, nr = m.n, tr.n_rigid
    z, vec = scipy.linalg.eig(newmark_state_space(m.beam, dt, m.alpha).A)
    lam = np.log(z.astype(complex)) / dt
    up = np.where(lam.imag > 1e-9)[0]
    q = vec[:n, up]
    share = np.abs(q[nr:]) ** 2 / np.maximum(np.sum(np.abs(q) ** 2, axis=0), 1e-300)
    rows, cols = linear_sum_assignment(1.0 - share)
    lams = np.full(n - nr, np.nan, complex)
    qs = [np.eye(n, dtype=complex)[nr + j] for j in range(n - nr)]
    for j, c in zip(rows, cols, strict=True):
        lams[j] = lam[up[c]]
        qs[j] = q[:, c] / np.linalg.norm(q[:, c])
    return lams, qs


def free_flight_stability(
    aircraft: Aircraft,
    speeds_ms: Sequence[float],
    rho: float = 1.225,
    n_modes: int = 16,
    wake_chords: float = 10.0,
    alpha: float = 0.01,
    progress: bool = False,
    gamma_dot_order: int = 2,
    tol_ms: float = 0.1,
    model: CoupledModel | None = None,
    about: str | None = None,
    workers: int | None = None,
    rigid_share: float = RIGID_SHARE,
) -> FreeFlightResult:
    """Root loci over ``speeds_ms`` (ascending) of a free-flying aircraft, the roots of the full
    discrete model tracked by Newton (module docstring), every crossing into Re lambda > 0 and
    back refined by bisection to ``tol_ms`` (zero-frequency roots ignored). ``about="trim"``:
    linearised about the trimmed, deformed aircraft at every speed (analysis/trimmed.py:
    reference-loading terms, phugoid); ``"undeformed"``: one model about the undeformed lattice
    with zero reference circulation (module docstring). Default: "trim" for a free aircraft,
    "undeformed" for a clamped one (which has no trim). ``workers``: processes that trim and
    build the models of the speed grid before the tracking (analysis/trimmed.py ``prebuilt``;
    default one per core, threads.default_workers; 1: serial, one continuation of the trims).
    ``model``: any model with the CoupledModel's root interface (n, beam, alpha, uvlm, dt(V),
    dynamic_matrices, dynamic_matrix, state_space(V, rho).A), e.g. the closed loop of
    control/closed_loop.py ``ClosedLoopModel``; ``rigid_share``: the rigid share above which a
    lightly damped root no elastic branch carries is reported (0: every such root)."""
    speeds = np.asarray(speeds_ms, float)
    t0 = time.perf_counter()
    if about is None:
        about = "trim" if aircraft.structure.is_free and model is None else "undeformed"
    if about not in ("trim", "undeformed"):
        raise CaseError("about", about, "'trim' or 'undeformed'")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):  # fmt: skip
        raise CaseError("workers", workers, "an integer >= 1 (processes)")
    if model is None and about == "trim":  # workers forked before numba's threads start
        from flexwing.analysis.trimmed import start_workers

        start_workers(default_workers() if workers is None else workers)
    with blas_threads(1):  # the trims and the first model too: split threads wait when loaded
        if model is None and about == "trim":
            from flexwing.analysis.trimmed import trimmed_model

            n_work = default_workers() if workers is None else workers
            model = trimmed_model(  # the roots need no control surface
                aircraft, speeds, rho, n_modes, wake_chords, alpha, gamma_dot_order,
                controls=(), workers=n_work,
            )  # fmt: skip
        if model is None:
            model = coupled_model(aircraft, n_modes, wake_chords, alpha, gamma_dot_order)
        tr = _tracker(aircraft, model, rigid_share)
    t1 = time.perf_counter()
    with speed_progress(progress, "free-flight stability: speeds", len(speeds)) as tick:
        with blas_threads(1):  # a threaded dense eig on 2 loaded cores is ~15x slower
            out = _sweep(tr, speeds, rho, tick, tol_ms)
    lam_el, rig_lam, rig_q, n_neutral, inst, t2, n_states, n_dense, lost = out
    t3 = time.perf_counter()
    names = tr.mode_names[: lam_el.shape[1]] + _rigid_names(
        tr, rig_lam, rig_q, phugoid=about == "trim"
    )
    for i in inst:
        i.branch += lam_el.shape[1] if i.branch_name.startswith("#") else 0
        i.branch_name = names[i.branch]
    for g in lost:
        g["name"] = names[g.pop("branch")]
    eig = np.concatenate([lam_el, rig_lam], axis=1)
    params = model_parameters(
        aircraft, model, wake_chords, alpha, gamma_dot_order, n_rigid_modes=tr.n_rigid,
        n_states=n_states, n_dense_solves=n_dense, neutral_tol_per_s=NEUTRAL_TOL,
        linearised_about=about, model_limits=(
            "inertial frame; about the trim at every speed (reference loading, phugoid)"
            if about == "trim"
            else "inertial frame, zero reference circulation: no phugoid"
        ),
    )  # fmt: skip
    known = np.isfinite(lam_el)
    return FreeFlightResult.found(
        speeds, rho, eig, names, inst, (t0, t1, t2, t3), n_neutral=n_neutral, parameters=params,
        model=model, unresolved=unresolved_summary(speeds, known, known, names[: known.shape[1]]),
        warnings=mode_count_warnings(n_modes, model.n - tr.n_rigid, "elastic modes")
        + [lost_branch_warning(g) for g in lost],
        lost_branches=lost,
    )  # fmt: skip


def lost_branch_warning(g: dict) -> str:
    """The user's warning for a branch the tracker could not follow (``_lost_branches``)."""
    found = g.get("crossing_ms")
    what = (
        "a crossing there may be missed"
        if found is None
        else f"followed by subdivision, it crosses Re lambda = 0 at {found:.2f} m/s (reported)"
    )
    return (f"branch '{g['name']}' (stable at {g['from_ms']:g} m/s) not followed from "
            f"{g['from_ms']:g} to {g['to_ms']:g} m/s: {what}; refine --speeds in that "
            f"interval")  # fmt: skip


def _sweep(tr: _Tracker, speeds: NDArray, rho: float, tick, tol_ms: float):
    """Elastic branches by Newton continuation from their in-vacuo roots (stability.py) and, at
    each speed in the same pass (its model built once), the rigid-body roots (``_RigidSweep``);
    crossings; also the size of A and the dense solves."""
    m = tr.model
    lam0, q0 = _invacuo(tr, float(speeds[0]))
    dts = np.full(len(speeds), np.nan)  # each speed's, once its model is there: a trimmed
    # study's models arrive speed by speed from the workers while the roots are followed
    rigid = _RigidSweep(tr, rho)

    def at_rest(V: float, modes: list[int]) -> list[BranchPoint]:
        lam, qs = (lam0, q0) if V == speeds[0] else _invacuo(tr, V)
        return solve_roots(m, V, 0.0, lam[modes], [qs[j] for j in modes])

    def each_speed(k: int, pts: list[BranchPoint | None]) -> None:
        dts[k] = time_step(m, float(speeds[k]))
        lam = np.array([np.nan if p is None else p.lam for p in pts], complex)
        rigid.step(float(speeds[k]), np.where(resolved(lam[None], dts[k : k + 1])[0], lam, np.nan))

    lam, hist = track_branches(
        m, speeds, rho, tick, invacuo=(np.abs(lam0.imag), at_rest), each_speed=each_speed
    )
    lam_el = np.where(resolved(lam, dts), lam, complex(np.nan, np.nan))
    rig_lam, rig_q = _rigid_branches(rigid.rig)
    t2 = time.perf_counter()
    rig_pts = [
        [BranchPoint(complex(lam_k[j]), q_k[j], 0, True) if np.isfinite(lam_k[j]) else None
         for j in range(len(lam_k))]
        for lam_k, q_k in zip(rig_lam, rig_q, strict=True)
    ]  # fmt: skip
    _prefetch_probes(m, speeds, (lam_el, rig_lam), tol_ms)
    inst = _crossings(tr, speeds, rho, lam_el, hist, tol_ms, tr.mode_names)
    inst += _crossings(
        tr, speeds, rho, rig_lam, rig_pts, tol_ms, [f"#{k}" for k in range(rig_lam.shape[1])]
    )
    n_el = lam_el.shape[1]
    lost = []
    for g in _lost_branches(speeds, lam_el, hist):
        k, j = g.pop("index"), g["branch"]
        lost += _recover(tr, rho, j, g, hist[k - 1][j], tol_ms, tr.mode_names, inst)
    rig_names = [f"#{b}" for b in range(rig_lam.shape[1])]
    for k, V0, V1, failed in rigid.events:
        for p in failed:
            b = int(np.nanargmin(np.abs(rig_lam[k - 1] - p.lam)))  # the branch it was on
            g = {"branch": n_el + b, "from_ms": V0, "to_ms": V1}
            lost += _recover(tr, rho, b, g, p, tol_ms, rig_names, inst)
    inst.sort(key=lambda x: x.sort_speed)
    n_neutral = np.array(rigid.n_neutral, int)
    return lam_el, rig_lam, rig_q, n_neutral, inst, t2, rigid.n_states, rigid.n_dense, lost


SUBDIVISION_LEVELS = 3  # a lost interval followed in 2**3 equal steps (each with halving)


def _lost_branches(speeds: NDArray, lam: NDArray, pts: list) -> list[dict]:
    """The intervals where a branch stable at their start was not followed to their end: it
    ends inside the grid, turns real or complex (it met another root in between) or, for a
    continued branch, Newton failed or the vector jumped (stability.accepted). A crossing into
    Re lambda > 0 there would otherwise be dropped without a word (a coarse speed step). The
    rigid roots' are the ``_RigidSweep.events``."""
    out = []
    for j in range(lam.shape[1]):
        for k in range(1, len(speeds)):
            a, c = lam[k - 1, j], lam[k, j]
            pa, pc = pts[k - 1][j], pts[k][j]
            if not np.isfinite(a) or _unstable(a) or pa is None:
                continue
            ends = not np.isfinite(c) or pc is None
            if ends or _is_real(a) != _is_real(c) or not accepted(pa, pc):
                out.append({"branch": j, "from_ms": float(speeds[k - 1]),
                            "to_ms": float(speeds[k]), "index": k})  # fmt: skip
    return out


def _recover(tr, rho, j, g, p, tol_ms, names, inst) -> list[dict]:
    """Branch j (root ``p`` at the start of the lost interval ``g``) followed through it by
    subdivision (``_subdivided``): [] where it is followed to the end; else [g], with its
    crossing (``crossing_ms``) appended to ``inst`` unless the grid's crossings have it."""
    for i in inst:
        if i.branch == j and i.branch_name == names[j] and i.speed_ms is not None \
                and g["from_ms"] <= i.speed_ms <= g["to_ms"]:  # fmt: skip
            return [{**g, "crossing_ms": i.speed_ms}]
    followed, found = _subdivided(tr, rho, j, g["from_ms"], p, g["to_ms"], tol_ms, names)
    if followed:
        return []
    if found is not None:
        inst.append(found)
    return [{**g, "crossing_ms": None if found is None else found.speed_ms}]


def _subdivided(tr, rho, j, Va, p, Vb, tol_ms, names) -> tuple[bool, FreeInstability | None]:
    """Branch j (root ``p`` at Va) followed to Vb in 2**SUBDIVISION_LEVELS steps (Newton with
    step halving, each model built at its speed: stability.continue_root), stopping where it
    fails, turns real or complex, or turns unstable: (followed to Vb stable, the crossing into
    Re lambda > 0 bracketed as the grid's (``_crossings``) or None)."""
    sub_V, sub_p = [Va], [p]
    for V in np.linspace(Va, Vb, 2**SUBDIVISION_LEVELS + 1)[1:]:
        q = continue_root(tr.model, rho, sub_V[-1], sub_p[-1], float(V))
        if not _followed(sub_p[-1], q):  # (every accepted root as real or complex as p)
            return False, None
        sub_V.append(float(V))
        sub_p.append(q)
        if _unstable(q.lam):
            break
    else:
        return True, None
    hist = [[x] for x in sub_p]
    lam = np.array([[x.lam] for x in sub_p], complex)
    found = _crossings(tr, np.array(sub_V), rho, lam, hist, tol_ms, [names[j]])
    for f in found:
        f.branch = j
    return False, found[0] if found else None


@dataclass
class _RigidSweep:
    """Rigid-body roots speed by speed (``rig``: (lambda, q) of the reported ones per speed) and
    the count of neutral ones: from the dense eigenvalues of A, refined by Newton on T, at the
    first speed and wherever the set may change (``_rigid_event``), elsewhere the previous
    speed's roots continued by Newton (stability.continue_branches)."""

    tr: _Tracker
    rho: float
    rig: list = field(default_factory=list)
    n_neutral: list = field(default_factory=list)
    pts: list = field(default_factory=list)  # followed roots (reported and watched)
    slopes: list = field(default_factory=list)
    V: float | None = None
    n_states: int = 0
    n_dense: int = 0
    events: list = field(default_factory=list)  # (k, V0, V1, stable reported roots lost)

    def step(self, V: float, lam_b: NDArray) -> None:
        """The roots at the next speed V, given the elastic branches' roots ``lam_b`` there."""
        tr, m, V0, new = self.tr, self.tr.model, self.V, None
        if V0 is not None:
            # every root followed (a closed loop, rigid_share < RIGID_SHARE): many roots, a
            # scheduled controller's set changing with V; a failed step is searched afresh
            halve = tr.rigid_share >= RIGID_SHARE
            new = []
            if self.pts:
                new = continue_branches(m, self.rho, V0, self.pts, V, self.slopes, halve=halve)
            if _rigid_event(tr, V0, self.pts, V, new, lam_b):
                if halve:  # (every root followed: a failed step is the rule, not a loss)
                    self._lost(V0, V, new)
                new = None
            else:
                self.slopes = [
                    (q.lam - p.lam) / (V - V0) for p, q in zip(self.pts, new, strict=True)
                ]
                self.n_neutral.append(self.n_neutral[-1])
        if new is None:
            r = tr.roots(V, self.rho)
            self.n_dense, self.n_states = self.n_dense + 1, self.n_states or r.n_states
            lam = r.lam
            self.n_neutral.append(int(sum(_neutral(x) for x in lam[np.isfinite(lam)])))
            idx = _rigid_roots(tr, r, WATCHED_REDUCED_DAMPING)
            qs = [tr.qvec(r, i) for i in idx]
            new = _distinct(_refined(solve_roots(m, V, self.rho, lam[idx], qs), lam[idx], qs),
                            lam_b)  # fmt: skip
            self.slopes = [_restart_slope(p.lam, V, r.dt) for p in new]
        self.pts, self.V = new, V
        self.rig.append([(p.lam, p.v) for p in new if _is_rigid(tr, V, p.lam, p.v)])

    def _lost(self, V0: float, V1: float, new: list[BranchPoint]) -> None:
        """Record the reported roots, stable at V0, whose continuation to V1 failed or turned
        real or complex (``events``): the dense search at V1 may chain them to another root."""
        tr = self.tr
        failed = [
            p for p, q in zip(self.pts, new, strict=True)
            if _is_rigid(tr, V0, p.lam, p.v) and not _unstable(p.lam) and not _followed(p, q)
        ]  # fmt: skip
        if failed:
            self.events.append((len(self.rig), V0, V1, failed))


def _refined(pts: list[BranchPoint], lam: NDArray, qs: list[NDArray]) -> list[BranchPoint]:
    """Newton's polish of the eigenvalues ``lam`` of A, or the eigenvalue itself where Newton
    ran off to another root (an ill-conditioned root of T: a closed loop's near a controller
    pole, which T_cl(z) carries)."""
    return [
        p
        if abs(p.lam - x) <= REFINE_TOL * max(abs(x), 1.0)
        else BranchPoint(complex(x), q, 0, True)
        for p, x, q in zip(pts, lam, qs, strict=True)
    ]


def _restart_slope(lam: complex, V: float, dt: float) -> complex:
    """d lambda / dV where a root is first followed: 0, or for a root beyond the resolved band
    (|Im lambda| dt > RESOLVED_OMEGA_DT: a discrete loop's, e.g. a controller chattering at
    z < 0) its z held, lambda = ln(z) V / ds."""
    return lam / V if abs(lam.imag) * dt > RESOLVED_OMEGA_DT else 0.0


def _rigid_event(
    tr: _Tracker, V0: float, pts: list[BranchPoint], V1: float, new: list[BranchPoint],
    lam_b: NDArray,
) -> bool:  # fmt: skip
    """True where the set of rigid roots may change from V0 to V1: a continued root failed or
    jumped, entered or left the reported (or the watched) set, turned real or complex, or met
    another root (rigid, or an elastic branch's ``lam_b``)."""
    for p, q in zip(pts, new, strict=True):
        if not _followed(p, q):
            return True
        for bound in (RIGID_REDUCED_DAMPING, WATCHED_REDUCED_DAMPING):
            if _is_rigid(tr, V0, p.lam, p.v, bound) != _is_rigid(tr, V1, q.lam, q.v, bound):
                return True
    return len(_distinct(new, lam_b)) < len(new)


def _distinct(pts: list[BranchPoint], lam_b: NDArray) -> list[BranchPoint]:
    """The converged roots of ``pts`` that no earlier one nor an elastic branch (``lam_b``)
    carries: the rigid roots of T, each once."""
    out: list[BranchPoint] = []
    for p in pts:
        seen = [q.lam for q in out] + list(lam_b[np.isfinite(lam_b)])
        if p.converged and all(abs(p.lam - x) > 1e-6 * max(abs(x), 1.0) for x in seen):
            out.append(p)
    return out


def _is_real(lam: complex) -> bool:
    return abs(lam.imag) <= 1e-6 * max(abs(lam), 1.0)


def _followed(p: BranchPoint, q: BranchPoint) -> bool:
    """q continues p: accepted (stability.accepted) and neither turned real nor complex."""
    return accepted(p, q) and _is_real(p.lam) == _is_real(q.lam)


def _rigid_names(
    tr: _Tracker, lam: NDArray, qs: list[list[NDArray | None]], phugoid: bool = True
) -> list[str]:
    """Flight-dynamics names of the rigid branches from the dominant rigid coordinate at their
    first speed: short period (heave/pitch, oscillatory), roll subsidence (roll, real), ...; a
    slow longitudinal root is the phugoid only about the trim (``phugoid``): about the
    undeformed aircraft the loads do not change with speed, so there is no phugoid and the root
    is named by its coordinate ('rigid heave (slow)', docs/flight-states.md)."""
    out = []
    for b in range(lam.shape[1]):
        k = int(np.where(np.isfinite(lam[:, b]))[0][0])
        s = tr.shares(qs[k][b])[: tr.n_rigid]
        coord = RIGID_NAMES[int(np.argmax(s))]
        f_hz = abs(lam[k, b].imag) / (2 * np.pi)
        osc, slow = f_hz >= 0.5, 1e-3 < f_hz < 0.5
        longitudinal = coord in ("fore-aft", "heave", "pitch")
        if s.sum() <= RIGID_SHARE:  # every root followed (a closed loop): a mostly elastic one
            name = tr.mechanism(qs[k][b])[1] or "elastic"
        elif longitudinal and osc:
            name = "short period"
        elif longitudinal and slow:
            name = "phugoid" if phugoid else f"rigid {coord} (slow)"
        elif not longitudinal and (osc or slow):
            name = "dutch roll"
        elif coord == "roll" and lam[k, b].real < -0.5:
            name = "roll subsidence"
        else:
            name = f"rigid {coord}" + ("" if osc else " (real)")
        while name in out:
            name += "'"
        out.append(name)
    return out


def _rigid_branches(rig: list[list[tuple[complex, NDArray]]]):
    """Rigid roots per speed chained into branches by nearest lambda + MAC (NaN where absent)."""
    cols: list[dict[int, tuple[complex, NDArray]]] = []  # branch -> {speed index: root}
    for k, roots in enumerate(rig):
        live = [b for b, br in enumerate(cols) if k - 1 in br]
        used: set[int] = set()
        if roots and live:
            cost = np.array(
                [
                    [
                        abs(l_c - cols[b][k - 1][0]) / (abs(cols[b][k - 1][0]) + 1.0)
                        + 1.0
                        - mac(q_c, cols[b][k - 1][1])
                        for l_c, q_c in roots
                    ]
                    for b in live
                ]
            )
            for rb, c in zip(*linear_sum_assignment(cost), strict=True):
                if cost[rb, c] < 1.0:
                    cols[live[rb]][k] = roots[c]
                    used.add(int(c))
            used |= _chain_leftovers(cols, live, roots, used, k)
        cols += [{k: roots[c]} for c in range(len(roots)) if c not in used]
    lam = np.full((len(rig), len(cols)), np.nan, complex)
    qs: list[list[NDArray | None]] = [[None] * len(cols) for _ in rig]
    for b, br in enumerate(cols):
        for k, (l_k, q_k) in br.items():
            lam[k, b], qs[k][b] = l_k, q_k
    return lam, qs


LEFTOVER_MAC = 0.9  # same mode shape: a branch ending at k - 1 and one starting at k are one


def _chain_leftovers(cols: list[dict], live: list[int], roots: list, used: set[int],
                     k: int) -> set[int]:  # fmt: skip
    """The roots at k left without a branch chained to the branches that end at k - 1, one to
    one, by MAC alone (>= LEFTOVER_MAC, both real or both complex): a real root near zero moves
    far relative to |lambda| between two speeds (the SFW's from -0.09 to +1.62 1/s over 5 m/s),
    so the nearest-lambda cost starts a new branch and its crossing is only bracketed, not
    bisected, though its shape is the same. The indices of the roots chained."""
    ended = [b for b in live if k not in cols[b]]
    free = [c for c in range(len(roots)) if c not in used]
    if not ended or not free:
        return set()
    cost = np.array([[1.0 - mac(roots[c][1], cols[b][k - 1][1])
                      if _is_real(roots[c][0]) == _is_real(cols[b][k - 1][0]) else 2.0
                      for c in free] for b in ended])  # fmt: skip
    out = set()
    for rb, c in zip(*linear_sum_assignment(cost), strict=True):
        if cost[rb, c] <= 1.0 - LEFTOVER_MAC:
            cols[ended[rb]][k] = roots[free[c]]
            out.add(free[c])
    return out


def _crossings(tr, speeds, rho, lam, points, tol_ms, names) -> list[FreeInstability]:
    """Every crossing into Re lambda > 0 and restabilisation of every branch where it has a
    root, bracketed to ``tol_ms`` by regula falsi (crossings.secant_bracket), each probe by
    Newton (stability.continue_root; ``_continue_off_neutral``)."""

    def describe(j: int, p: BranchPoint, kind: str) -> dict:
        mode, mech, parts = tr.mechanism(p.v)
        if names[j].startswith("#") and kind == "divergence":
            kind = "flight dynamics"  # a slow rigid-body root (phugoid, spiral...)
        return {"mechanism": mech, "participation": parts, "kind": kind, "mode": mode,
                "branch_name": names[j]}  # fmt: skip

    def root_at(j: int, Va: float, pa: BranchPoint, Vb: float) -> BranchPoint:
        return _continue_off_neutral(tr, rho, Va, pa, Vb)

    known = np.isfinite(lam)
    return find_crossings(  # each probe a trim and a model: fewer than bisection's
        speeds, points, known, _unstable, root_at, describe, tol_ms, FreeInstability,
        secant_bracket,
    )  # fmt: skip


def _continue_off_neutral(tr: _Tracker, rho: float, Va: float, pa: BranchPoint,
                          Vb: float) -> BranchPoint:  # fmt: skip
    """stability.continue_root, or where it lands on a neutral z = 1 root from a root that is
    not, the root of A at Vb nearest to ``pa`` that is neither neutral nor of the other kind
    (real / complex), refined by Newton (``_refined``): a slow real rigid root near zero (the
    SFW's heave root at -0.09 1/s) shares its shape with the neutral heave translation, so
    Newton from it converges there (MAC-accepted) and its crossing would read as never reached."""
    p = continue_root(tr.model, rho, Va, pa, Vb)
    if not _neutral(p.lam) or _neutral(pa.lam):
        return p
    r = tr.roots(Vb, rho)
    lam = r.lam
    near = [i for i in np.where(np.isfinite(lam))[0]
            if not _neutral(lam[i]) and _is_real(lam[i]) == _is_real(pa.lam)]  # fmt: skip
    if not near:
        return p
    i = int(min(near, key=lambda i: abs(lam[i] - pa.lam)))
    q = tr.qvec(r, i)
    return _refined(solve_roots(tr.model, Vb, rho, lam[[i]], [q]), lam[[i]], [q])[0]


def _prefetch_probes(model, speeds: NDArray, lams: Sequence[NDArray], tol_ms: float) -> None:
    """The models at the first probes of every crossing (crossings.secant_probes, where a
    branch turns unstable or back between two grid speeds) built together, on the workers and
    here (a trimmed model's ``prefetch``), before the crossings ask for them one by one."""
    prefetch = getattr(model, "prefetch", None)
    if prefetch is None:
        return
    probes = []
    for lam in lams:
        for j in range(lam.shape[1]):
            for i in range(1, len(speeds)):
                a, b = lam[i - 1, j], lam[i, j]
                if np.isfinite(a) and np.isfinite(b) and _unstable(a) != _unstable(b):
                    probes += secant_probes(speeds[i - 1], a.real, speeds[i], b.real, tol_ms)
    prefetch(probes)


def _unstable(lam: complex) -> bool:
    """Re lambda > 0, a zero-frequency neutral rigid root excepted."""
    return bool(np.isfinite(lam) and lam.real > 0 and not _neutral(lam))
