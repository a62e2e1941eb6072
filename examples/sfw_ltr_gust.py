"""The scheduled LQG-LTR in nonlinear 1-cos gusts from the trim (issue 15, "BFF suppression":
deflections within +/-10 deg and rates within +/-100 deg/s in the nonlinear gust runs).

The runs are `flexwing simulate` from the trim (10 x 4 SFW, the run's 10-chord wake and step,
the servo with its limits), one folder per run under OUT, named by ``run_name``:

    flexwing simulate sfw --set n_elements=10 --set m_chordwise=4 --speed 45 --time 2 \
        --controller examples/sfw_control/ltr.npz --gust 1-cos:length=8,amplitude=0.25 \
        --out OUT/cl_V45_L8_A0.25          # ol_...: the same without --controller
    flexwing simulate ... --speed 45 --time 2 --controller ... --out OUT/cl_V45_nogust

    python examples/sfw_ltr_gust.py OUT        # the table (markdown), OUT/gust_runs.json and
                                               # OUT/control_ltr_gust.png
    python examples/sfw_ltr_gust.py OUT CTRL   # another controller's actuator (default ltr.npz)

Another lattice is the runs' ``--set m_chordwise=8`` (with a controller designed there, e.g.
``flexwing control sfw --set m_chordwise=8 ...``); this script reads the mesh from nothing
but the histories. Where the history says at which rate the controller ran (the commands'
``controller_rate``: "own", at its dt_c, held over ``dt_c / dt`` steps, or "re-sampled" by
Tustin to the run's step) the table has it.

From each history.h5: the servo deflections about the trim (``control/deflections``, row k the
servo at t_(k+1)), their peak hinge rate within each step and the step's mean rate
(``servo_rates``: the servo model limits the mean; the peak is the start of the step's
exponential), the steps on the rate limit, the pitch rate
(``beta``[:, 4]) and the flapwise root bending moment M2 of the root element (``root_loads_B``
[:, 4], frame B, e2: docs/conventions.md). The gust's share of a closed-loop run is the run less
the no-gust run at the same speed (``cl_V<V>_nogust``: the 10-chord wake's start-up drift);
"decays" compares the gust share's last 0.25 s with its peak.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import h5py
import numpy as np

from flexwing.control.controller import load_controller

NAME = re.compile(r"(cl|ol)_V(\d+(?:\.\d+)?)_L(\d+(?:\.\d+)?)_A(\d+(?:\.\d+)?)$")
TAIL_S = 0.25  # the window of "decays to trim"
DECAYED = 0.1  # gust share's tail below this fraction of its peak: decayed


def read_run(folder: Path) -> dict:
    """The histories of one run (pitch rate, root M2, servo) and its parameters."""
    with h5py.File(folder / "history.h5", "r") as f:
        n = int(f.attrs["n_steps"])
        out = {
            "t": f["time_s"][:n],
            "q": f["beta"][:n, 4],
            "m2": f["root_loads_B"][:n, 4],
            "params": json.loads(f.attrs["parameters"]),
        }
        if "control" in f:
            g = f["control"]
            out["delta"] = g["deflections"][:n, 0]
            out["command"] = g["commands"][:n, 0]
            if "controller_rate" in g["commands"].attrs:
                out["controller_rate"] = str(g["commands"].attrs["controller_rate"])
                out["controller_dt_s"] = float(g["commands"].attrs["controller_dt_s"])
    return out


def servo_rates(run: dict, bandwidth_hz: float, limit_deg_s: float):
    """The servo's mean rate over each step, its peak hinge rate within the step (rad/s) and
    whether the step was rate-limited. Unlimited, the step is the exponential of Eq. P1 from
    delta_k towards the held command c_k, fastest at its start: 2 pi f (c_k - delta_k); limited
    (the step's change clipped to the limit times dt, control/nonlinear.py), a ramp at it."""
    dt = run["params"]["dt_s"]
    delta = np.concatenate([[0.0], run["delta"]])  # row k: delta at t_(k+1); delta(t_0) = trim
    mean = np.diff(delta) / dt
    w = 2 * np.pi * bandwidth_hz
    free_step = (1 - np.exp(-w * dt)) * (run["command"] - delta[:-1])
    limited = np.abs(free_step) > np.radians(limit_deg_s) * dt * (1 + 1e-12)
    peak = np.where(limited, np.abs(mean), w * np.abs(run["command"] - delta[:-1]))
    return mean, peak, limited


def divergence(t: np.ndarray, q: np.ndarray, t_free_s: float, q_big: float = 0.5) -> dict:
    """When |q| first exceeds ``q_big`` (rad/s) and the growth rate (1/s) of the peaks of |q|
    from ``t_free_s`` (the gust passed) up to ``q_big`` (the log of the maxima fitted by a line)."""
    a = np.abs(q)
    peaks = np.nonzero((a[1:-1] > a[:-2]) & (a[1:-1] >= a[2:]))[0] + 1
    band = peaks[(t[peaks] >= t_free_s) & (a[peaks] < q_big)]
    over = np.nonzero(a > q_big)[0]
    return {
        "t_abs_q_over_0.5_s": float(t[over[0]]) if len(over) else None,
        "growth_1_s": float(np.polyfit(t[band], np.log(a[band]), 1)[0]) if len(band) > 1 else None,
    }


def figures_of(run: dict, ref: dict | None, bandwidth_hz: float, limit_deg_s: float) -> dict:
    """Bounded, decay, peaks of one run (a closed-loop one less its no-gust reference)."""
    t, n = run["t"], len(run["t"])
    out = {
        "steps": n,
        "t_reached_s": float(t[-1]),
        "max_abs_q_rad_s": float(np.max(np.abs(run["q"]))),
        "abs_q_last_0.25s_rad_s": float(np.max(np.abs(run["q"][t >= t[-1] - TAIL_S]))),
        "peak_root_m2_Nm": float(np.max(np.abs(run["m2"] - run["m2"][0]))),
    }
    if "controller_rate" in run:
        out |= {k: run[k] for k in ("controller_rate", "controller_dt_s")}
    if "delta" not in run:  # open loop: the divergence
        gust = run["params"]["gust"]
        out |= divergence(t, run["q"], gust["length"] / run["params"]["speed_ms"] + 0.1)
    if ref is not None:
        m = min(n, len(ref["t"]))
        q_g = run["q"][:m] - ref["q"][:m]
        m2_g = run["m2"][:m] - ref["m2"][:m]
        tail = t[:m] >= t[m - 1] - TAIL_S
        out |= {
            "gust_peak_root_m2_Nm": float(np.max(np.abs(m2_g))),
            "gust_root_m2_tail_ratio": float(np.max(np.abs(m2_g[tail])) / np.max(np.abs(m2_g))),
            "gust_q_tail_ratio": float(np.max(np.abs(q_g[tail])) / np.max(np.abs(q_g))),
        }
    if "delta" in run:
        mean, peak, limited = servo_rates(run, bandwidth_hz, limit_deg_s)
        out |= {
            "max_abs_deflection_deg": float(np.degrees(np.max(np.abs(run["delta"])))),
            "max_abs_rate_deg_s": float(np.degrees(np.max(peak))),
            "max_abs_step_mean_rate_deg_s": float(np.degrees(np.max(np.abs(mean)))),
            "steps_on_rate_limit": int(np.sum(limited)),
        }
        if ref is not None:
            d_g = run["delta"][:m] - ref["delta"][:m]
            out["gust_deflection_tail_ratio"] = float(
                np.max(np.abs(d_g[tail])) / np.max(np.abs(d_g))
            )
    return out


def plot(runs: dict, bandwidth_hz: float, limit_deg_s: float, path: Path) -> None:
    """Per speed (columns): deflection, peak hinge rate of each step and pitch rate of the
    closed-loop gust runs other than the 0.25 m/s ones (the largest amplitudes within the rate
    limit and beyond it), the open-loop runs' pitch rate dashed, the limits dotted."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parsed = {k: NAME.match(k).groups() for k in runs if NAME.match(k)}
    speeds = sorted({float(g[1]) for g in parsed.values()})
    fig, axs = plt.subplots(3, len(speeds), figsize=(12, 9), sharex=True, squeeze=False)
    for k, (loop, V, L, A) in sorted(parsed.items(), key=lambda kv: float(kv[1][2])):
        col, r = speeds.index(float(V)), runs[k]
        if loop == "ol":
            axs[2, col].plot(r["t"], r["q"], "k--", lw=0.8, label=f"open loop, {L} m, {A} m/s")
            continue
        if float(A) == 0.25:
            continue
        mean, peak, _ = servo_rates(r, bandwidth_hz, limit_deg_s)
        lab = f"{L} m, {A} m/s"
        axs[0, col].plot(r["t"], np.degrees(r["delta"]), label=lab)
        axs[1, col].plot(r["t"], np.degrees(np.sign(mean) * peak), label=lab)
        axs[2, col].plot(r["t"], r["q"], label=lab)
    for col, V in enumerate(speeds):
        axs[0, col].set_title(f"{V:g} m/s: scheduled LQG-LTR, nonlinear, 1-cos gusts")
        for s in (-1, 1):
            axs[1, col].axhline(s * limit_deg_s, color="r", ls=":", lw=0.8)
        axs[2, col].set_ylim(-0.8, 0.8)
        axs[2, col].set_xlabel("t (s)")
        axs[0, col].legend(fontsize=7)
        axs[2, col].legend(fontsize=7)
    axs[0, 0].set_ylabel("elevons about trim (deg)")
    axs[1, 0].set_ylabel("peak hinge rate in the step (deg/s)")
    axs[2, 0].set_ylabel("pitch rate q (rad/s)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def main() -> None:
    out = Path(sys.argv[1])
    ctrl_path = sys.argv[2] if len(sys.argv) > 2 else "examples/sfw_control/ltr.npz"
    act = load_controller(ctrl_path).info["actuators"][0]
    bw, limit = act["bandwidth_hz"], act["max_rate_deg_s"]
    runs = {p.name: read_run(p) for p in sorted(out.iterdir()) if (p / "history.h5").exists()}
    runs = {k: r for k, r in runs.items() if k.startswith("ol_") or "delta" in r}  # not started
    table = {}
    for name, run in runs.items():
        ref = (
            runs.get(f"cl_V{run['params']['speed_ms']:g}_nogust")
            if name.startswith("cl_")
            else None
        )
        table[name] = figures_of(run, None if name.endswith("nogust") else ref, bw, limit)
    (out / "gust_runs.json").write_text(json.dumps(table, indent=1))
    keys = ["t_reached_s", "max_abs_q_rad_s", "abs_q_last_0.25s_rad_s", "max_abs_deflection_deg",
            "max_abs_rate_deg_s", "max_abs_step_mean_rate_deg_s", "steps_on_rate_limit",
            "peak_root_m2_Nm", "gust_peak_root_m2_Nm", "gust_q_tail_ratio",
            "gust_root_m2_tail_ratio", "gust_deflection_tail_ratio", "t_abs_q_over_0.5_s",
            "growth_1_s"]  # fmt: skip
    print("| run | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 1) + "|")
    for name, row in table.items():
        cells = [f"{row[k]:.4g}" if row.get(k) is not None else "-" for k in keys]
        print(f"| {name} | " + " | ".join(cells) + " |")
    rates = {f"{r['controller_rate']} at {r['controller_dt_s']:.5g} s" for r in table.values()
             if "controller_rate" in r}  # fmt: skip
    if rates:
        print("controller rate (the histories' controller_rate):", "; ".join(sorted(rates)))
    plot(runs, bw, limit, out / "control_ltr_gust.png")


if __name__ == "__main__":
    main()
