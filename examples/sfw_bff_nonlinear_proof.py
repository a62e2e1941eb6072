"""Body-freedom-flutter suppression proven in nonlinear free flight (issue 15, "Proven nonlinear").

At each speed above the open-loop BFF (45 and 55 m/s on the 10 x 4 SFW, BFF 40.3 m/s) two
nonlinear free-flight runs from the trim with a small command pulse on the outboard elevons:
open loop (a zero controller, the same servo) and closed loop (the controller FILE). The open
loop is stopped once it has diverged (|q| above ``--q-stop``); the closed loop runs ``--time``
seconds. The matrix pencil (analysis/identify.py) of the closed-loop pitch rate gives the
dominant mode's decay rate and frequency, compared with the linear closed-loop eigenvalue of
the same controller on the full-order plant (control/closed_loop.py, Eq. L1).

    python examples/sfw_bff_nonlinear_proof.py run --controller ctl/controller.npz \
        --speed 45 --loop closed --out proof          # one run: proof/run_45_closed.npz
    python examples/sfw_bff_nonlinear_proof.py analyse --controller ctl/controller.npz \
        --out proof [--linear-wake-chords 20]         # the table, proof_wake<W>.json, figure

``--m-chordwise 8`` (both steps) flies the 10 x 8 lattice instead of the design mesh 10 x 4
(its BFF 40.5 m/s, its step half as long); ``analyse`` refuses runs of another mesh.

The run's step is the linear model's dt = ds / V (a wake panel as long as a bound panel), so
the nonlinear and linear eigenvalues are at the same sampling; the wake is 40 chords (the
default 10 chords starts the trim with a net force of -0.71 % W, docs/control.md).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from flexwing.aero.lattice import aircraft_grids
from flexwing.aero.unsteady import UVLMOptions
from flexwing.analysis.identify import dominant_oscillation
from flexwing.cases.sfw import sfw
from flexwing.control.controller import Controller, load_controller
from flexwing.control.nonlinear import (
    ControllerInTheLoop,
    closed_loop_hooks,
    linear_closed_loop_roots,
    zero_like,
)
from flexwing.coupling.body_frame_dynamic import simulate_free_flight_aeroelastic
from flexwing.coupling.trim import trim
from flexwing.linear.assemble import coupled_model
from flexwing.linear.uvlm import panel_length

N_ELEMENTS, M_CHORDWISE = 10, 4  # the design mesh (``--m-chordwise`` for another lattice)
N_MODES, WAKE_CHORDS_LINEAR = 8, 4.0  # the controller's design model (flexwing control defaults)
RHO = 1.225
RECORDED = ["q", "root_mx", "az_cg"]  # read beside the controller's own sensors


class Diverged(Exception):
    """The open-loop run has left the linear range: stop it."""


def aircraft_and_model(
    linear: bool = False, wake_chords: float = WAKE_CHORDS_LINEAR, m_chordwise: int = M_CHORDWISE
):
    """The SFW of the runs and (``linear``) its coupled model with a ``wake_chords`` wake."""
    ac = sfw(0.1, n_elements=N_ELEMENTS, m_chordwise=m_chordwise)
    return ac, (coupled_model(ac, N_MODES, wake_chords, 0.01, 2) if linear else None)


def at_speed(ctrl, V: float) -> Controller:
    """The controller at V: a scheduled one's point design there (``.at``), else itself."""
    return ctrl.at(V) if hasattr(ctrl, "at") else ctrl


def run_one(args) -> None:
    """One nonlinear run (open or closed loop) at one speed, written to OUT/run_<V>_<loop>.npz."""
    ac, _ = aircraft_and_model(m_chordwise=args.m_chordwise)
    ctrl = at_speed(load_controller(args.controller), args.speed)
    if args.loop == "open":
        ctrl = zero_like(ctrl)
    V = float(args.speed)
    dt = args.dt or panel_length(aircraft_grids(ac)[0]) / V  # the linear model's ds / V
    t_wall, t_cpu = time.time(), time.process_time()
    tr = trim(ac, V, RHO)
    amp = np.radians(args.pulse_deg)
    pulse = lambda t: np.full(len(ctrl.output_names), amp if t <= args.pulse_s else 0.0)  # noqa: E731
    loop, hist = closed_loop_hooks(ac, ctrl, dt, tr, pulse)
    rec = ControllerInTheLoop(ac, zero_like(ctrl, RECORDED), dt)  # a reader only
    recorded, t_rec = [], []

    def on_step(k, t, state, uv):
        loop.on_step(k, t, state, uv)
        recorded.append(rec.sensors(state))
        t_rec.append(t)
        if abs(recorded[-1][0]) > args.q_stop:
            raise Diverged(
                f"|q| = {abs(recorded[-1][0]):.3f} rad/s > {args.q_stop} at t = {t:.3f} s"
            )

    status = "completed"
    try:
        simulate_free_flight_aeroelastic(
            ac,
            args.time,
            dt=dt,
            speed=V,
            rho=RHO,
            trim_result=tr,
            control_history=hist,
            on_step=on_step,
            uvlm_options=UVLMOptions(wake_length_chords=args.wake_chords),
        )
    except Diverged as exc:
        status = f"diverged: {exc}"
    except Exception as exc:  # the coupled iteration failing is a result here, kept with its rows
        status = f"failed: {type(exc).__name__}: {exc}"
    h = loop.history.arrays()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    np.savez(
        out / f"run_{V:g}_{args.loop}.npz",
        time_s=h["time_s"],
        sensors=h["sensors"],
        commands=h["commands"],
        deflections=h["deflections"],
        sensor_names=np.array(loop.names),
        recorded=np.array(recorded),
        recorded_names=np.array(RECORDED),
        dt=dt,
        status=status,
        wall_s=time.time() - t_wall,
        cpu_s=time.process_time() - t_cpu,
        pulse_deg=args.pulse_deg,
        pulse_s=args.pulse_s,
        wake_chords=args.wake_chords,
        m_chordwise=args.m_chordwise,
        controller_rate=h["controller_rate"],
        controller_dt_s=h["controller_dt_s"],
    )
    print(
        f"V = {V:g} m/s, {args.loop} loop: {status}; {len(h['time_s'])} steps of {dt:.5f} s, "
        f"controller {h['controller_rate'].item()} at {h['controller_dt_s'].item():.5f} s, "
        f"wall {time.time() - t_wall:.0f} s, cpu {time.process_time() - t_cpu:.0f} s"
    )


def check_mesh(run, m_chordwise: int, path) -> None:
    """The run ``run`` (its .npz) flew the lattice ``m_chordwise``, else a one-line exit (a run
    written before the option flew the design mesh)."""
    m_run = int(run["m_chordwise"]) if "m_chordwise" in run else M_CHORDWISE
    if m_run != m_chordwise:
        raise SystemExit(
            f"{path}: a run on {N_ELEMENTS} x {m_run}, analysed with --m-chordwise "
            f"{m_chordwise}: expected --m-chordwise {m_run}"
        )


def analyse(args) -> None:
    out = Path(args.out)
    ac, model = aircraft_and_model(True, args.linear_wake_chords, args.m_chordwise)
    ctrl = load_controller(args.controller)
    rows, report = [], {"runs": {}, "comparison": [], "linear_wake_chords": args.linear_wake_chords}
    for V in args.speeds:
        for which in ("open", "closed"):
            f = out / f"run_{V:g}_{which}.npz"
            if not f.is_file():
                print(f"missing {f}")
                continue
            d = np.load(f)
            check_mesh(d, args.m_chordwise, f)
            t, q = d["time_s"], d["recorded"][:, 0]
            mx = d["recorded"][:, 1]
            late = t >= t[-1] - 1.0
            report["runs"][f"{V:g}_{which}"] = {
                "status": str(d["status"]),
                "t_end_s": float(t[-1]),
                "max_abs_q_rad_s": float(np.abs(q).max()),
                "last_1s_max_abs_q_rad_s": float(np.abs(q[late]).max()),
                "max_abs_root_mx_Nm": float(np.abs(mx).max()),
                "last_1s_max_abs_root_mx_Nm": float(np.abs(mx[late]).max()),
                "max_abs_deflection_deg": float(np.degrees(np.abs(d["deflections"]).max())),
                "max_abs_rate_deg_s": float(
                    np.degrees(
                        np.abs(np.diff(np.concatenate([[0.0], d["deflections"][:, 0]]))).max()
                        / float(d["dt"])
                    )
                ),
                "wall_s": float(d["wall_s"]),
                "cpu_s": float(d["cpu_s"]),
            }
            if "controller_rate" in d:  # "own" (held over N steps) or "re-sampled" (Tustin)
                report["runs"][f"{V:g}_{which}"]["controller_rate"] = str(d["controller_rate"])
            c = at_speed(ctrl, V)
            c = c if which == "closed" else zero_like(c)
            lam_lin = linear_closed_loop_roots(model, ac, c, V, RHO)
            t_from = float(d["pulse_s"]) + (0.2 if which == "closed" else 0.05)
            lam_nl, a, poles, amps = dominant_oscillation(t, q, t_from, args.order, 0.5)
            j = np.argmin(np.abs(lam_lin - lam_nl))
            lin = complex(lam_lin[j])
            sig_err = abs(lam_nl.real / lin.real - 1)
            f_err = abs(lam_nl.imag / lin.imag - 1)
            rows.append((V, which, lam_nl, lin, sig_err, f_err))
            report["comparison"].append(
                {
                    "speed_ms": V,
                    "loop": which,
                    "nonlinear_decay_1_s": -lam_nl.real,
                    "nonlinear_hz": lam_nl.imag / (2 * np.pi),
                    "linear_decay_1_s": -lin.real,
                    "linear_hz": lin.imag / (2 * np.pi),
                    "decay_rel_error": sig_err,
                    "frequency_rel_error": f_err,
                    "pencil_order": args.order,
                    "fit_from_s": t_from,
                    "pencil_poles": [
                        [p.real, p.imag / (2 * np.pi), abs(x)]
                        for p, x in zip(poles, amps, strict=True)
                    ],
                    "linear_least_damped": sorted(
                        [[r.real, r.imag / (2 * np.pi)] for r in lam_lin if r.imag > 0.5],
                        reverse=True,
                    )[:5],
                }
            )
    print(
        f"{'V m/s':>6} {'loop':>6} {'decay NL':>9} {'decay lin':>9} {'err':>6} "
        f"{'Hz NL':>7} {'Hz lin':>7} {'err':>6}"
    )
    for V, which, nl, lin, se, fe in rows:
        print(
            f"{V:6.1f} {which:>6} {-nl.real:9.3f} {-lin.real:9.3f} {100 * se:5.1f}% "
            f"{nl.imag / 2 / np.pi:7.3f} {lin.imag / 2 / np.pi:7.3f} {100 * fe:5.1f}%"
        )
    for k, r in report["runs"].items():
        print(k, json.dumps(r))
    (out / f"proof_wake{args.linear_wake_chords:g}.json").write_text(json.dumps(report, indent=1))
    figures(out, args.speeds, args.m_chordwise)


def figures(out: Path, speeds, m_chordwise: int = M_CHORDWISE) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, len(speeds), figsize=(5 * len(speeds), 8), sharex=True, squeeze=False)
    for c, V in enumerate(speeds):
        for which, style in (("open", "r-"), ("closed", "b-")):
            f = out / f"run_{V:g}_{which}.npz"
            if not f.is_file():
                continue
            d = np.load(f)
            t = d["time_s"]
            ax[0, c].plot(t, d["recorded"][:, 0], style, lw=0.8, label=f"{which} loop")
            ax[1, c].plot(t, d["recorded"][:, 1], style, lw=0.8)
            ax[2, c].plot(t, np.degrees(d["deflections"][:, 0]), style, lw=0.8)
        bff = {4: 40.3, 8: 40.5}.get(m_chordwise)
        bff = f" (open-loop BFF {bff} m/s)" if bff else ""
        ax[0, c].set_title(f"SFW {N_ELEMENTS} x {m_chordwise}, {V:g} m/s{bff}")
        ax[0, c].set_ylabel("q (rad/s)")
        ax[1, c].set_ylabel("root M_x - trim (N m)")
        ax[2, c].set_ylabel("elevon - trim (deg)")
        ax[2, c].set_xlabel("t (s)")
        ax[0, c].legend()
        for a in ax[:, c]:
            a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "bff_nonlinear_proof.png", dpi=110)
    print(f"wrote {out / 'bff_nonlinear_proof.png'}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=["run", "analyse"])
    p.add_argument("--controller", required=True)
    p.add_argument("--out", default="proof")
    p.add_argument("--speed", type=float, default=45.0)
    p.add_argument(
        "--speeds", type=lambda s: [float(x) for x in s.split(",")], default=[45.0, 55.0]
    )
    p.add_argument("--loop", choices=["open", "closed"], default="closed")
    p.add_argument("--time", type=float, default=10.0)
    p.add_argument("--dt", type=float, default=None)
    p.add_argument("--pulse-deg", type=float, default=0.5)
    p.add_argument("--pulse-s", type=float, default=0.05)
    p.add_argument("--wake-chords", type=float, default=40.0)
    p.add_argument("--q-stop", type=float, default=0.5)
    p.add_argument("--order", type=int, default=12)
    p.add_argument(
        "--m-chordwise",
        type=int,
        default=M_CHORDWISE,
        help="chordwise panels of the SFW lattice (the design mesh: 4)",
    )
    p.add_argument(
        "--linear-wake-chords",
        type=float,
        default=WAKE_CHORDS_LINEAR,
        help="wake of the linear model the eigenvalues come from (the design model's: 4)",
    )
    args = p.parse_args()
    (run_one if args.what == "run" else analyse)(args)


if __name__ == "__main__":
    main()
