"""Gust-load alleviation of the SFW at 30 m/s (below the BFF), issue 15 "Gust-load alleviation".

1. ``design``: the GLA LQG (control/gla.py: root_mx weighted in Q, the outboard elevons) on the
   10 x 4 SFW (8 modes, 4-chord wake) at 30 m/s; the linear 1-cos responses (Eq. G1, the gust
   convected over the collocation points) open and closed loop over the gust lengths: the peak
   root bending moment and its reduction, the servo demand per m/s; OUT/gla_linear.json, the
   controller OUT/gla_controller.npz and the figure OUT/gla_linear.png.
2. ``nonlinear``: nonlinear free-flight runs from the trim, open loop (the same servo, c = 0)
   and closed loop, through the 1-cos gust at the small and the large amplitude, each minus
   the same run without the gust (the trim's slow drift); the nonlinear peaks against the
   linear prediction at the small amplitude, the reduction at the large one (actuator limits
   applied by the servo); OUT/gla_nonlinear_<L>.json and the figure OUT/gla_nonlinear_<L>.png.
   ``--large auto``: the largest gust the design keeps within the servo's limits at that
   length by the linear prediction (5 % margin, 0.05 m/s steps), at most 3 m/s (10 % of V).

The linear prediction of a run is the plant about the run's trim (``gla.trim_gust_plant``);
the undeformed one (the design plant) is written beside it.

    python examples/sfw_gla.py design --out gla
    python examples/sfw_gla.py nonlinear --out gla --length 8 --small 0.1 --large auto
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from flexwing.aero.unsteady import UVLMOptions
from flexwing.cases.sfw import sfw
from flexwing.control.controller import load_controller
from flexwing.control.gla import (
    GLA_SENSORS,
    gla_controller,
    gust_plant,
    gust_response,
    trim_gust_plant,
)
from flexwing.control.nonlinear import simulate_closed_loop, zero_like
from flexwing.control.plant import parse_actuators
from flexwing.coupling.dynamic import GustSpec
from flexwing.coupling.trim import trim
from flexwing.linear.assemble import coupled_model

MESH = {"n_elements": 10, "m_chordwise": 4}
N_MODES, WAKE_CHORDS_LINEAR, RHO, SPEED = 8, 4.0, 1.225, 30.0
LENGTHS_M = [2.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, 32.0]
# the rate-aware design (docs/control.md): root_mx 100 times, the CoG acceleration 1000 times
# (it holds the long gusts: 16 m keeps > 30 %), command change 3e6 (the 2 m gust asks 113 deg/s
# per m/s instead of 200: within the rate limit up to 0.88 m/s); the first design of the
# trials (gla3): --rate-weight 1e4 --cg-weight 1e2
DESIGN = {"mx_weight": 1e2, "rate_weight": 3e6, "az_cg_weight": 1e3}
LARGE_CAP_MS, LIMIT_MARGIN = 3.0, 0.95
I_MX = list(GLA_SENSORS).index("root_mx")


def t_end_for(L: float) -> float:
    """The gust's passage and three of its durations after (the slow rigid response)."""
    return max(2.0, 3 * L / SPEED + 1.0)


def design_weights(args) -> dict:
    """The lqg weights of gla_controller from the command line."""
    return {"mx_weight": args.mx_weight, "rate_weight": args.rate_weight,
            "sensor_weights": {"az_cg": args.cg_weight}}  # fmt: skip


def largest_in_limits(row: dict, act) -> float:
    """m/s: the largest gust whose linear demand (per m/s, ``row``) stays within the servo's
    rate and deflection limits."""
    rate = act.max_rate_deg_s / row["rate_deg_s"]
    return min(rate, act.max_deflection_deg / row["deflection_deg"])


def peaks(gp, ctrl, lengths) -> list[dict]:
    """Peak |root_mx| (N m), deflection (deg) and rate (deg/s) per m/s of gust per length."""
    out = []
    for L in lengths:
        r = gust_response(gp, ctrl, GustSpec("1-cos", 1.0, L), t_end_for(L))
        out.append(
            {
                "length_m": L,
                "root_mx_Nm": float(np.abs(r["sensors"][:, I_MX]).max()),
                "t_peak_s": float(r["time_s"][np.argmax(np.abs(r["sensors"][:, I_MX]))]),
                "deflection_deg": float(np.degrees(np.abs(r["deflections"]).max())),
                "rate_deg_s": float(np.degrees(np.abs(r["rates"]).max())),
            }
        )
    return out


def design(args) -> None:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_wall, t_cpu = time.time(), time.process_time()
    ac = sfw(0.1, **{**MESH, "m_chordwise": args.m_chordwise})
    model = coupled_model(ac, N_MODES, WAKE_CHORDS_LINEAR, 0.01, 2)
    acts = parse_actuators(ac, None)
    weights = design_weights(args)
    ctrl = gla_controller(model, ac, SPEED, acts, list(GLA_SENSORS), RHO, **weights)
    ctrl.save(out / "gla_controller")
    gp = gust_plant(model, ac, SPEED, acts, list(GLA_SENSORS), RHO)
    gp_trim = trim_gust_plant(ac, trim(ac, SPEED, RHO), N_MODES, WAKE_CHORDS_LINEAR, acts,
                              list(GLA_SENSORS), RHO)  # fmt: skip
    from flexwing.control.closed_loop import closed_loop_matrices

    z = np.linalg.eigvals(closed_loop_matrices(gp.plant, ctrl)[0])
    ol, cl = peaks(gp, None, LENGTHS_M), peaks(gp, ctrl, LENGTHS_M)
    ol_t, cl_t = peaks(gp_trim, None, LENGTHS_M), peaks(gp_trim, ctrl, LENGTHS_M)
    rows = []
    growth = float(np.log(abs(z).max()) / gp.plant.dt)
    print(
        f"GLA LQG at {SPEED:g} m/s, order {ctrl.order}, fastest closed-loop growth {growth:.2e} 1/s"
    )
    print(
        f"{'L m':>5} {'open N m':>9} {'closed':>8} {'reduction':>9} "
        f"{'deg/(m/s)':>9} {'deg/s/(m/s)':>11} | about the trim: open, closed, reduction, "
        "largest gust within the limits"
    )
    for o, c, ot, ct in zip(ol, cl, ol_t, cl_t, strict=True):
        red, red_t = 1 - c["root_mx_Nm"] / o["root_mx_Nm"], 1 - ct["root_mx_Nm"] / ot["root_mx_Nm"]
        amax = largest_in_limits(ct, acts[0])
        rows.append({"open": o, "closed": c, "reduction": red, "open_trim": ot, "closed_trim": ct,
                     "reduction_trim": red_t, "largest_in_limits_m_s": amax})  # fmt: skip
        print(
            f"{o['length_m']:5g} {o['root_mx_Nm']:9.1f} {c['root_mx_Nm']:8.1f} {100 * red:8.1f}% "
            f"{c['deflection_deg']:9.2f} {c['rate_deg_s']:11.1f} | {ot['root_mx_Nm']:7.1f} "
            f"{ct['root_mx_Nm']:7.1f} {100 * red_t:5.1f}% {amax:5.2f} m/s"
        )
    worst_o = max(r["open"]["root_mx_Nm"] for r in rows)
    worst_c = max(r["closed"]["root_mx_Nm"] for r in rows)
    print(
        f"design load (worst over the lengths): {worst_o:.1f} -> {worst_c:.1f} N m per m/s "
        f"({100 * (1 - worst_c / worst_o):.1f} % reduction)"
    )
    report = {
        "speed_ms": SPEED,
        "design": weights,
        "m_chordwise": args.m_chordwise,
        "controller_order": ctrl.order,
        "closed_loop_max_growth_1_s": growth,
        "per_m_s_of_gust": rows,
        "design_load_open_Nm": worst_o,
        "design_load_closed_Nm": worst_c,
        "wall_s": time.time() - t_wall,
        "cpu_s": time.process_time() - t_cpu,
    }
    (out / "gla_linear.json").write_text(json.dumps(report, indent=1))
    figure_linear(out, gp, ctrl, rows)


def figure_linear(out: Path, gp, ctrl, rows) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    L = [r["open"]["length_m"] for r in rows]
    ax[0].plot(L, [r["open"]["root_mx_Nm"] for r in rows], "ro-", label="open loop")
    ax[0].plot(L, [r["closed"]["root_mx_Nm"] for r in rows], "bs-", label="GLA closed loop")
    ax[0].set_xlabel("gust length (m)")
    ax[0].set_ylabel("peak |root M_x| per m/s of gust (N m)")
    ax[0].legend()
    L_peak = max(rows, key=lambda r: r["open"]["root_mx_Nm"])["open"]["length_m"]
    g = GustSpec("1-cos", 1.0, L_peak)
    for c, style, name in ((None, "r-", "open loop"), (ctrl, "b-", "GLA")):
        r = gust_response(gp, c, g, t_end_for(L_peak))
        ax[1].plot(r["time_s"], r["sensors"][:, I_MX], style, label=name)
        ax[2].plot(r["time_s"], np.degrees(r["deflections"][:, 0]), style, label=name)
    ax[1].set_title(f"1-cos gust, L = {L_peak:g} m, 1 m/s, {SPEED:g} m/s (linear)")
    ax[1].set_ylabel("root M_x (N m)")
    ax[2].set_ylabel("outboard elevons (deg)")
    for a in ax[1:]:
        a.set_xlabel("t (s)")
        a.legend()
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "gla_linear.png", dpi=110)
    print(f"wrote {out / 'gla_linear.png'}")


def nonlinear(args) -> None:
    out = Path(args.out)
    if args.large == "auto":
        rows = json.loads((out / "gla_linear.json").read_text())["per_m_s_of_gust"]
        row = next((r for r in rows if abs(r["open"]["length_m"] - args.length) < 1e-9), None)
        if row is None:
            raise SystemExit(f"--length {args.length:g}: --large auto needs one of {LENGTHS_M}")
        large = min(LARGE_CAP_MS, np.floor(20 * LIMIT_MARGIN * row["largest_in_limits_m_s"]) / 20)
        print(f"large amplitude {large:g} m/s (within the limits by the linear demand)")
        args.large = float(large)
    try:
        args.large = float(args.large)
    except ValueError:
        raise SystemExit(f"--large {args.large}: a gust amplitude (m/s) or auto") from None
    ac = sfw(0.1, **MESH)
    ctrl = load_controller(out / "gla_controller.npz")
    opts = UVLMOptions(wake_length_chords=args.wake_chords)
    dt = ctrl.dt  # the design plant's step at 30 m/s (ds / V)
    tr = trim(ac, SPEED, RHO)
    T = args.time or t_end_for(args.length) - 1.0
    runs = {}
    for which, c in (("open", zero_like(ctrl)), ("closed", ctrl)):
        for amp in (0.0, args.small, args.large):
            t_wall, t_cpu = time.time(), time.process_time()
            g = GustSpec("1-cos", amp, args.length) if amp else None
            status = "completed"
            try:
                _, h = simulate_closed_loop(
                    ac, c, SPEED, T, RHO, dt=dt, trim_result=tr, gust=g, uvlm_options=opts
                )
            except Exception as exc:  # a failed run is a result: stated in the report
                status, h = f"failed: {type(exc).__name__}: {exc}", None
            runs[(which, amp)] = (h, status, time.time() - t_wall, time.process_time() - t_cpu)
            print(
                f"{which} loop, {amp:g} m/s: {status}, wall {runs[(which, amp)][2]:.0f} s, "
                f"cpu {runs[(which, amp)][3]:.0f} s",
                flush=True,
            )
    model = coupled_model(ac, N_MODES, WAKE_CHORDS_LINEAR, 0.01, 2)
    acts = parse_actuators(ac, None)
    gp0 = gust_plant(model, ac, SPEED, acts, list(GLA_SENSORS), RHO)
    gp = trim_gust_plant(ac, tr, N_MODES, WAKE_CHORDS_LINEAR, acts, list(GLA_SENSORS), RHO)
    report = {"length_m": args.length, "wake_chords": args.wake_chords, "time_s": T, "dt_s": dt,
              "linear_prediction": "about the trim (gla.trim_gust_plant)", "runs": {}}  # fmt: skip
    curves = {}
    for which in ("open", "closed"):
        base = runs[(which, 0.0)][0]
        g1 = GustSpec("1-cos", 1.0, args.length)
        lin = gust_response(gp, None if which == "open" else ctrl, g1, T)
        lin0 = gust_response(gp0, None if which == "open" else ctrl, g1, T)
        for amp in (args.small, args.large):
            h, status, wall, cpu = runs[(which, amp)]
            if h is None or base is None:
                report["runs"][f"{which}_{amp:g}"] = {"status": status}
                continue
            n = min(len(h["time_s"]), len(base["time_s"]), len(lin["time_s"]))
            mx = h["sensors"][:n, I_MX] - base["sensors"][:n, I_MX]
            lin_mx = amp * lin["sensors"][:n, I_MX]
            curves[(which, amp)] = (h["time_s"][:n], mx, lin_mx, h["deflections"][:n, 0])
            rate = np.diff(np.concatenate([[0.0], h["deflections"][:n, 0]])) / dt
            report["runs"][f"{which}_{amp:g}"] = {
                "status": status,
                "amplitude_m_s": amp,
                "peak_root_mx_Nm": float(np.abs(mx).max()),
                "linear_peak_root_mx_Nm": float(np.abs(lin_mx).max()),
                "nonlinear_over_linear": float(np.abs(mx).max() / np.abs(lin_mx).max()),
                "linear_undeformed_peak_root_mx_Nm": float(
                    amp * np.abs(lin0["sensors"][:n, I_MX]).max()
                ),
                "max_abs_deflection_deg": float(np.degrees(np.abs(h["deflections"][:n]).max())),
                "max_abs_rate_deg_s": float(np.degrees(np.abs(rate).max())),
                "wall_s": wall,
                "cpu_s": cpu,
            }
    for amp in (args.small, args.large):
        o, c = report["runs"].get(f"open_{amp:g}", {}), report["runs"].get(f"closed_{amp:g}", {})
        if "peak_root_mx_Nm" in o and "peak_root_mx_Nm" in c:
            red = 1 - c["peak_root_mx_Nm"] / o["peak_root_mx_Nm"]
            lin_red = 1 - c["linear_peak_root_mx_Nm"] / o["linear_peak_root_mx_Nm"]
            report[f"reduction_{amp:g}"] = {"nonlinear": red, "linear": lin_red}
            print(
                f"{amp:g} m/s: peak root M_x open {o['peak_root_mx_Nm']:.2f} (linear "
                f"{o['linear_peak_root_mx_Nm']:.2f}), closed {c['peak_root_mx_Nm']:.2f} (linear "
                f"{c['linear_peak_root_mx_Nm']:.2f}) N m: reduction {100 * red:.1f} % "
                f"(linear {100 * lin_red:.1f} %); closed loop deflection "
                f"{c['max_abs_deflection_deg']:.2f} deg, rate {c['max_abs_rate_deg_s']:.1f} deg/s"
            )
    (out / f"gla_nonlinear_{args.length:g}.json").write_text(json.dumps(report, indent=1))
    np.savez(
        out / f"gla_nonlinear_{args.length:g}.npz",
        **{f"{w}_{a:g}_{k}": v for (w, a), c in curves.items()
           for k, v in zip(("time_s", "root_mx", "linear_root_mx", "deflection"), c, strict=True)},
    )  # fmt: skip
    figure_nonlinear(out, args, curves)


def figure_nonlinear(out: Path, args, curves) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    for col, amp in enumerate((args.small, args.large)):
        for which, style in (("open", "r"), ("closed", "b")):
            if (which, amp) not in curves:
                continue
            t, mx, lin, d = curves[(which, amp)]
            ax[0, col].plot(t, mx, style + "-", label=f"{which} loop, nonlinear")
            ax[0, col].plot(t, lin, style + "--", label=f"{which} loop, linear")
            ax[1, col].plot(t, np.degrees(d), style + "-", label=f"{which} loop")
        ax[0, col].set_title(f"1-cos gust L = {args.length:g} m, {amp:g} m/s, {SPEED:g} m/s")
        ax[0, col].set_ylabel("root M_x - no-gust run (N m)")
        ax[1, col].set_ylabel("outboard elevons - trim (deg)")
        ax[1, col].set_xlabel("t (s)")
        ax[0, col].legend(fontsize=8)
        for a in ax[:, col]:
            a.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / f"gla_nonlinear_{args.length:g}.png", dpi=110)
    print(f"wrote {out / f'gla_nonlinear_{args.length:g}.png'}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", choices=["design", "nonlinear"])
    p.add_argument("--out", default="gla")
    p.add_argument("--length", type=float, default=8.0)
    p.add_argument("--small", type=float, default=0.1)
    p.add_argument("--large", default="auto", help="m/s, or auto (the module docstring)")
    p.add_argument("--mx-weight", type=float, default=DESIGN["mx_weight"])
    p.add_argument("--rate-weight", type=float, default=DESIGN["rate_weight"])
    p.add_argument("--cg-weight", type=float, default=DESIGN["az_cg_weight"])
    p.add_argument("--m-chordwise", type=int, default=MESH["m_chordwise"],
                   help="design only: chordwise panels (dt = ds/V), a mesh check")  # fmt: skip
    p.add_argument("--time", type=float, default=None)
    p.add_argument("--wake-chords", type=float, default=40.0)
    args = p.parse_args()
    (design if args.what == "design" else nonlinear)(args)


if __name__ == "__main__":
    main()
