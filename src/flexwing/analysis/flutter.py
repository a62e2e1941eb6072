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
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from flexwing.analysis.stability import (
    BranchPoint,
    blas_threads,
    continue_root,
    damping,
    participation,
    track_branches,
)
from flexwing.linear.assemble import CoupledModel, coupled_model
from flexwing.model.parts import Aircraft

OSCILLATORY_HZ = 0.5  # a root below this frequency is treated as a real (static) root


@dataclass
class Instability:
    """A crossing of branch ``branch`` into instability at ``speed_ms`` (frequency at the
    crossing, Hz), its restabilisation (m/s, None if it stays unstable to the end of the range),
    the least damping ratio reached in between and the structural modes that take part."""

    branch: int
    speed_ms: float
    frequency_hz: float
    restabilises_ms: float | None
    min_damping_ratio: float
    speed_min_damping_ms: float
    mechanism: str
    participation: dict[str, float]
    kind: str = "flutter"  # or "divergence"

    def to_dict(self) -> dict:
        return {
            "speed_ms": self.speed_ms,
            "frequency_hz": self.frequency_hz,
            "restabilises_ms": self.restabilises_ms,
            "min_damping_ratio": self.min_damping_ratio,
            "speed_min_damping_ms": self.speed_min_damping_ms,
            "mechanism": self.mechanism,
            "kind": self.kind,
            "branch": self.branch,
            "participation": self.participation,
        }


@dataclass
class FlutterResult:
    """Root locus (``eigenvalues`` lambda (n_speeds, n_branches), 1/s) over ``speeds_ms``, every
    instability, the flutter onset (first oscillatory crossing; None if none in the range) and
    the divergence speed (real root through z = 1, exact) with its dynamic pressure."""

    speeds_ms: NDArray
    rho: float
    eigenvalues: NDArray
    branch_names: list[str]
    instabilities: list[Instability]
    flutter_speed_ms: float | None
    flutter_frequency_hz: float | None
    flutter_mechanism: str | None
    divergence_speed_ms: float
    divergence_q_pa: float
    parameters: dict = field(default_factory=dict)
    timings_s: dict = field(default_factory=dict)
    model: CoupledModel | None = field(default=None, repr=False)

    @property
    def frequencies_hz(self) -> NDArray:
        return np.abs(self.eigenvalues.imag) / (2 * np.pi)

    @property
    def damping_ratios(self) -> NDArray:
        return damping(self.eigenvalues)

    def to_dict(self) -> dict:
        """Plain JSON-ready summary with the root-locus data."""
        return {
            "flutter_speed_ms": self.flutter_speed_ms,
            "flutter_frequency_hz": self.flutter_frequency_hz,
            "flutter_mechanism": self.flutter_mechanism,
            "divergence_speed_ms": self.divergence_speed_ms,
            "divergence_q_pa": self.divergence_q_pa,
            "instabilities": [i.to_dict() for i in self.instabilities],
            "rho": self.rho,
            "root_locus": {
                "speeds_ms": self.speeds_ms.tolist(),
                "branches": self.branch_names,
                "real": self.eigenvalues.real.T.tolist(),
                "imag": self.eigenvalues.imag.T.tolist(),
                "frequency_hz": self.frequencies_hz.T.tolist(),
                "damping_ratio": self.damping_ratios.T.tolist(),
            },
            "parameters": self.parameters,
            "timings_s": self.timings_s,
        }


def _short(desc: str) -> str:
    return desc.split(" (")[0]


def _mechanism(model: CoupledModel, v: NDArray, threshold: float = 0.1) -> tuple[str, dict]:
    share = participation(v, model.beam)
    names = model.beam.descriptions or model.beam.names
    order = np.argsort(share)[::-1]
    parts = {_short(names[j]): float(share[j]) for j in order if share[j] >= 0.02}
    main = [_short(names[j]) for j in order if share[j] >= threshold]
    return " / ".join(main), parts


def divergence_speed(model: CoupledModel, rho: float) -> tuple[float, float]:
    """Lowest V with K - rho V^2 H(1) singular (real root through z = 1): (V_D, q_D)."""
    H1 = model.steady_aero_stiffness()
    mu = np.linalg.eigvals(np.linalg.solve(model.beam.K, H1))
    real = mu[(np.abs(mu.imag) <= 1e-9 * np.abs(mu).max()) & (mu.real > 0)].real
    if real.size == 0:
        return float("inf"), float("inf")
    m = float(real.max())
    return float(np.sqrt(1.0 / (rho * m))), 0.5 / m


def _bisect(model, rho, Va, pa, Vb, unstable_at_b: bool, tol: float) -> tuple[float, BranchPoint]:
    """Bisection on the speed for the zero of the damping ratio between (Va, pa) and Vb."""
    while Vb - Va > tol:
        Vm = 0.5 * (Va + Vb)
        pm = continue_root(model, rho, Va, pa, Vm)
        if (damping(np.array([pm.lam]))[0] < 0) == unstable_at_b:
            Vb = Vm
        else:
            Va, pa = Vm, pm
    return 0.5 * (Va + Vb), pa


def find_instabilities(
    model: CoupledModel,
    speeds: NDArray,
    history: list[list[BranchPoint]],
    rho: float,
    tol_ms: float = 1e-2,
) -> list[Instability]:
    """Every crossing into instability and every restabilisation of every branch, refined."""
    lam = np.array([[p.lam for p in row] for row in history])
    g = damping(lam)
    f = np.abs(lam.imag) / (2 * np.pi)
    out = []
    for j in range(lam.shape[1]):
        unstable = g[:, j] < 0
        i = 0
        while i < len(speeds):
            if not unstable[i]:
                i += 1
                continue
            # onset between i - 1 and i (or unstable from the first speed)
            if i == 0:
                V_on, p_on = float(speeds[0]), history[0][j]
            else:
                V_on, p_on = _bisect(
                    model, rho, speeds[i - 1], history[i - 1][j], speeds[i], True, tol_ms
                )
            k = i
            while k < len(speeds) and unstable[k]:
                k += 1
            V_off = None
            if k < len(speeds):
                V_off, _ = _bisect(
                    model, rho, speeds[k - 1], history[k - 1][j], speeds[k], False, tol_ms
                )
            seg = slice(i, k)
            im = int(np.argmin(g[seg, j])) + i
            f_on = float(abs(p_on.lam.imag) / (2 * np.pi))
            kind = "flutter" if f[i, j] >= OSCILLATORY_HZ else "divergence"
            mech, parts = _mechanism(model, p_on.v)
            out.append(
                Instability(
                    branch=j,
                    speed_ms=float(V_on),
                    frequency_hz=f_on,
                    restabilises_ms=None if V_off is None else float(V_off),
                    min_damping_ratio=float(g[im, j]),
                    speed_min_damping_ms=float(speeds[im]),
                    mechanism=mech if kind == "flutter" else f"divergence (real root): {mech}",
                    participation=parts,
                    kind=kind,
                )
            )
            i = k
    return sorted(out, key=lambda x: x.speed_ms)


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
        if progress:
            from rich.console import Console
            from rich.progress import Progress

            with Progress(console=Console(stderr=True), transient=True) as bar:
                task = bar.add_task("flutter: speeds", total=len(speeds) - 1)
                lam, hist = track_branches(model, speeds, rho, lambda: bar.advance(task))
        else:
            lam, hist = track_branches(model, speeds, rho)
        t2 = time.perf_counter()
        inst = find_instabilities(model, speeds, hist, rho)
    V_D, q_D = (np.inf, np.inf) if deformed else divergence_speed(model, rho)
    tracked = [i for i in inst if i.kind == "divergence" and abs(i.speed_ms / V_D - 1) < 1e-3]
    for i in tracked:
        i.mechanism += " (z = 1: K - rho V^2 H(1) singular)"
    if np.isfinite(V_D) and speeds[0] <= V_D <= speeds[-1] and not tracked:
        mech = "static divergence (K - rho V^2 H(1) singular)"
        inst.append(Instability(-1, V_D, 0.0, None, 0.0, V_D, mech, {}, "divergence"))
        inst.sort(key=lambda x: x.speed_ms)
    t3 = time.perf_counter()
    flutter = [i for i in inst if i.kind == "flutter"]
    first = flutter[0] if flutter else None
    names = [_short(d) for d in (model.beam.descriptions or model.beam.names)][: lam.shape[1]]
    params = dict(aircraft.parameters)
    params.update(
        {
            "n_modes": model.n,
            "wake_chords": wake_chords,
            "alpha": alpha,
            "gamma_dot_order": gamma_dot_order,
            "n_bound_rings": model.uvlm.n_rings,
            "n_wake_rings": model.uvlm.n_wake,
            "alpha_deg": float(alpha_deg),
            "linearised_about": "static equilibrium" if deformed else "undeformed wing",
        }
    )
    return FlutterResult(
        speeds_ms=speeds,
        rho=float(rho),
        eigenvalues=lam,
        branch_names=names,
        instabilities=inst,
        flutter_speed_ms=None if first is None else first.speed_ms,
        flutter_frequency_hz=None if first is None else first.frequency_hz,
        flutter_mechanism=None if first is None else first.mechanism,
        divergence_speed_ms=V_D,
        divergence_q_pa=q_D,
        parameters=params,
        timings_s={"model": t1 - t0, "tracking": t2 - t1, "refinement": t3 - t2},
        model=model,
    )


def _deformed_model(aircraft, speeds, rho, alpha_deg, n_modes, wake_chords, alpha, order):
    """A ScheduledModel about the static aeroelastic equilibrium at every speed."""
    from flexwing.analysis.trimmed import trim_basis
    from flexwing.coupling.static import static_aeroelastic
    from flexwing.linear.beam import linear_beam
    from flexwing.linear.scheduled import ScheduledModel

    basis = linear_beam(aircraft.structure, None, n_modes)
    a = np.radians(alpha_deg)

    def build(V: float) -> CoupledModel:
        state = static_aeroelastic(aircraft, V, alpha_deg, rho).state
        return coupled_model(
            aircraft, n_modes, wake_chords, alpha, order, state=state,
            V_dir_A=(np.cos(a), 0.0, np.sin(a)), basis=trim_basis(aircraft, basis, state),
        )  # fmt: skip

    return ScheduledModel(build, build(float(speeds[0])))
