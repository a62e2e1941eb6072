"""Flutter and divergence of a clamped aircraft from the coupled linear model (Eq. 9).

At every speed the structural branches of the discrete model are followed (analysis/stability.py,
exact roots of the full-order model); every crossing of a branch into instability (|z| > 1,
damping ratio < 0) and every restabilisation is refined by bisection on the speed. The flutter
onset is the first oscillatory crossing. Divergence is the real root through z = 1: at z = 1
the model reduces to K q = rho V^2 H(1) q, solved exactly as a generalised eigenproblem.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from flexwing.analysis.crossings import (
    Crossing,
    StabilityResult,
    branch_lambdas,
    resolved,
    unresolved_summary,
)
from flexwing.analysis.stability import (
    BranchPoint,
    blas_threads,
    branch_crossings,
    model_parameters,
    participation,
    speed_progress,
    time_step,
    track_branches,
)
from flexwing.errors import ConvergenceError
from flexwing.linear.assemble import CoupledModel, coupled_model
from flexwing.model.parts import Aircraft
from flexwing.structure.validity import mode_count_warnings


class Instability(Crossing):
    """A crossing of branch ``branch`` of the clamped aircraft into instability (fields:
    analysis/crossings.py ``Crossing``; docs/flutter.md lists their meaning)."""


@dataclass
class FlutterResult(StabilityResult):
    """Root locus (``eigenvalues`` lambda (n_speeds, n_branches), 1/s) over ``speeds_ms``, every
    instability, the flutter onset (first oscillatory crossing; None if none in the range) and
    the divergence speed (real root through z = 1, exact) with its dynamic pressure (fields:
    analysis/crossings.py ``StabilityResult``)."""

    divergence_speed_ms: float
    divergence_q_pa: float
    resolved: NDArray | None = None  # (n_speeds, n_branches): the root is trusted there

    def own_keys(self) -> dict:
        """The divergence (crossings.JSON_KEYS)."""
        return {"divergence_speed_ms": self.divergence_speed_ms,
                "divergence_q_pa": self.divergence_q_pa}  # fmt: skip

    def root_locus(self) -> dict:
        """The root locus for JSON with where each root is resolved."""
        ok = None if self.resolved is None else self.resolved.T.astype(bool).tolist()
        return {**super().root_locus(), "resolved": ok}


def _short(desc: str) -> str:
    return desc.split(" (")[0]


def _mechanism(
    model: CoupledModel, v: NDArray, threshold: float = 0.1, share: NDArray | None = None
) -> tuple[str, dict]:
    """Modes with a share >= ``threshold`` of v (kinetic energy, or the given ``share``); the
    largest alone where none reaches it (a full-order model spreads the energy over many nodal
    DOFs: never a blank mechanism)."""
    share = participation(v, model.beam) if share is None else share
    names = model.beam.descriptions or model.beam.names
    order = np.argsort(share)[::-1]
    parts = {_short(names[j]): float(share[j]) for j in order if share[j] >= 0.02}
    main = [_short(names[j]) for j in order if share[j] >= threshold] or [_short(names[order[0]])]
    return " / ".join(main), parts


def divergence_mode(model: CoupledModel, rho: float) -> tuple[float, float, NDArray | None]:
    """(V_D, q_D, share): the lowest speed with K q = rho V^2 H(1) q and the share of each
    structural coordinate in it, |p_j^* (K q)_j| / sum with p the left vector: the share of
    each modal stiffness in dV_D (the stiffness the air overcomes: 1st torsion for an unswept
    wing, bending for a forward-swept one). None when no real positive root exists."""
    H1 = model.steady_aero_stiffness()
    K = model.beam.K
    mu, left, right = scipy.linalg.eig(H1, K, left=True, right=True)  # H q = mu K q
    with np.errstate(invalid="ignore"):
        ok = np.where(np.isfinite(mu) & (np.abs(mu.imag) <= 1e-9 * np.nanmax(np.abs(mu))))[0]
    ok = ok[mu.real[ok] > 0]
    if ok.size == 0:
        return float("inf"), float("inf"), None
    j = ok[np.argmax(mu.real[ok])]
    m = float(mu.real[j])
    w = np.abs(np.conj(left[:, j]) * (K @ right[:, j]))
    return float(np.sqrt(1.0 / (rho * m))), 0.5 / m, w / w.sum()


def find_instabilities(
    model: CoupledModel,
    speeds: NDArray,
    history: list[list[BranchPoint | None]],
    rho: float,
    tol_ms: float = 1e-2,
) -> list[Instability]:
    """Every crossing into instability and every restabilisation of every branch where the
    model resolves it, refined by bisection to ``tol_ms`` (analysis/crossings.py), each
    midpoint continued by Newton from the known side (stability.branch_crossings)."""
    known = resolved(branch_lambdas(history), [time_step(model, V) for V in speeds])

    def describe(j: int, p: BranchPoint, kind: str) -> dict:
        mech, parts = _mechanism(model, p.v)
        if kind == "divergence":
            mech = f"divergence (real root): {mech}"
        return {"mechanism": mech, "participation": parts}

    return branch_crossings(
        model, speeds, rho, history, known, _unstable, describe, tol_ms, Instability
    )


def _unstable(lam: complex) -> bool:
    """Damping ratio below zero: Re lambda > 0."""
    return bool(lam.real > 0)


def flutter_analysis(
    aircraft: Aircraft,
    speeds_ms: Sequence[float],
    rho: float = 1.0,
    n_modes: int | None = 20,
    wake_chords: float = 10.0,
    alpha: float = 0.01,
    gamma_dot_order: int = 2,
    progress: bool = False,
    model: CoupledModel | None = None,
    alpha_deg: float = 0.0,
    deformed: bool = False,
) -> FlutterResult:
    """Root locus, every instability (refined by bisection), flutter onset and divergence of a
    clamped aircraft at density ``rho`` over ``speeds_ms`` (ascending).

    ``alpha_deg``: the wing at this incidence; the model is linearised about the lifting
    lattice (reference-loading terms, linear/loading.py). ``deformed``: about the static
    aeroelastic equilibrium at every speed instead of the undeformed wing (one model per speed,
    linear/scheduled.py); divergence then comes from the tracked real roots only (the static
    equilibrium itself ceases to exist there)."""
    speeds = np.asarray(speeds_ms, float)
    t0 = time.perf_counter()
    e = (np.cos(np.radians(alpha_deg)), 0.0, np.sin(np.radians(alpha_deg)))
    if model is None and deformed:
        model = _deformed_model(
            aircraft, speeds, rho, alpha_deg, n_modes, wake_chords, alpha, gamma_dot_order
        )
    elif model is None:
        model = coupled_model(aircraft, n_modes, wake_chords, alpha, gamma_dot_order, V_dir_A=e)
    t1 = time.perf_counter()
    with blas_threads(1):
        with speed_progress(progress, "flutter: speeds", len(speeds) - 1) as tick:
            lam, hist = track_branches(model, speeds, rho, tick)
        t2 = time.perf_counter()
        inst = find_instabilities(model, speeds, hist, rho)
    V_D, q_D, div_share = (np.inf, np.inf, None) if deformed else divergence_mode(model, rho)
    inst = _with_exact_divergence(model, inst, speeds, V_D, div_share)
    t3 = time.perf_counter()
    ok = resolved(lam, [time_step(model, V) for V in speeds])
    names = [_short(d) for d in (model.beam.descriptions or model.beam.names)][: lam.shape[1]]
    params = model_parameters(
        aircraft, model, wake_chords, alpha, gamma_dot_order, alpha_deg=float(alpha_deg),
        linearised_about="static equilibrium" if deformed else "undeformed wing",
    )  # fmt: skip
    return FlutterResult.found(
        speeds, rho, np.where(ok, lam, complex(np.nan, np.nan)), names, inst, (t0, t1, t2, t3),
        divergence_speed_ms=V_D, divergence_q_pa=q_D, parameters=params, model=model, resolved=ok,
        unresolved=unresolved_summary(speeds, ok, np.isfinite(lam), names),
        warnings=mode_count_warnings(n_modes, model.n),
    )  # fmt: skip


def _with_exact_divergence(model, inst, speeds, V_D, div_share) -> list[Instability]:
    """The tracked divergence at V_D labelled from the exact divergence shape q (K q = rho V_D^2
    H(1) q), or, when no branch carries it, the exact divergence added as its own entry."""
    if not np.isfinite(V_D):
        return inst
    exact = "(z = 1: K - rho V^2 H(1) singular)"
    mech, parts = _mechanism(model, None, share=div_share)
    tracked = False
    for i in inst:
        if i.kind == "divergence" and i.speed_ms is not None and abs(i.speed_ms / V_D - 1) < 1e-3:
            i.mechanism, i.participation, tracked = (
                f"divergence (real root): {mech} {exact}",
                parts,
                True,
            )
    if speeds[0] <= V_D <= speeds[-1] and not tracked:
        above = speeds[speeds >= V_D]
        inst.append(
            Instability(
                -1,
                float(V_D),
                0.0,
                None,
                -1.0,
                float(above[0]),
                f"static divergence: {mech} {exact}",
                parts,
                "divergence",
            )  # fmt: skip
        )
        inst.sort(key=lambda x: x.sort_speed)
    return inst


def _equilibrium_at(solve, aircraft, V: float, alpha_deg: float, rho: float):
    """The static aeroelastic equilibrium state at speed V; a failure says at which speed."""
    where = f"static aeroelastic equilibrium at {V:g} m/s (alpha {alpha_deg:g} deg, --deformed)"
    try:
        r = solve(aircraft, V, alpha_deg, rho)
    except ConvergenceError as exc:
        raise ConvergenceError(f"{where}: {exc}", exc.residual_history, speed_ms=V) from exc
    if not getattr(r, "converged", True):
        raise ConvergenceError(f"{where}: {r.message}", r.residual_history, speed_ms=V)
    return r.state


def _deformed_model(aircraft, speeds, rho, alpha_deg, n_modes, wake_chords, alpha, order):
    """A ScheduledModel about the static aeroelastic equilibrium at every speed."""
    from flexwing.analysis.trimmed import trim_basis
    from flexwing.coupling.static import static_aeroelastic
    from flexwing.linear.beam import linear_beam
    from flexwing.linear.scheduled import ScheduledModel

    basis = linear_beam(aircraft.structure, None, n_modes)
    a = np.radians(alpha_deg)

    def build(V: float) -> CoupledModel:
        state = _equilibrium_at(static_aeroelastic, aircraft, V, alpha_deg, rho)
        return coupled_model(
            aircraft, n_modes, wake_chords, alpha, order, state=state,
            V_dir_A=(np.cos(a), 0.0, np.sin(a)), basis=trim_basis(aircraft, basis, state),
        )  # fmt: skip

    return ScheduledModel(build, build(float(speeds[0])))
