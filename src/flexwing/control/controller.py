"""A discrete controller with named inputs (sensors) and outputs (actuator commands), its
sample time, and its files (.npz + .mat, no pickle).

x_k(k+1) = A x_k(k) + B y(k),  c(k) = C x_k(k) + D y(k).

At a plant step dt_p other than the controller's dt the closed-loop analysis uses the same
controller re-sampled by the bilinear (Tustin) map through its continuous equivalent,

    s = (2 / dt) (z - 1) / (z + 1):  A_c = (2/dt) (A + I)^-1 (A - I),  B_c = (2/dt) (A + I)^-1 B,
    C_c = 2 C (A + I)^-1,  D_c = D - C (A + I)^-1 B,

(``resampled``), the emulation of the design at the plant's rate: exact for a static gain,
within O((omega dt)^2) of the design below a tenth of either sampling rate.

Scheduled controller (``points``: point designs at ``schedule_ms``, the scheduling variable
the flight speed ``speed_ms``): at speed V between the design speeds V_i <= V <= V_i+1 the
command is the blend of the two neighbouring point controllers, both run on the sensors,

    c = (1 - w) c_i + w c_i+1,   w = (V - V_i) / (V_i+1 - V_i),                            (S1)

one realisation (block-diagonal A, stacked B, weighted C and D; ``at``), the nearest point
design outside the range. At a design speed it is that point's controller. Points with the same
A and C (the fixed-order design of fixed_order.py: gains in B and D only) blend to one
realisation of their own order, c = C (zI - A)^-1 ((1 - w) B_i + w B_i+1) y + ..., the same
transfer exactly.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg
import scipy.signal
from numpy.typing import NDArray

from flexwing.errors import CaseError
from flexwing.linear.statespace import save_npz_mat
from flexwing.written import note_read


@dataclass
class Controller:
    """The controller (module docstring): ``input_names`` the sensors it reads,
    ``output_names`` the commands c_<actuator> (rad) it writes, ``dt`` (s), ``info`` the
    design record (design, speeds, weights, reduction, actuators with their limits)."""

    A: NDArray
    B: NDArray
    C: NDArray
    D: NDArray
    dt: float
    input_names: list[str]
    output_names: list[str]
    design: str
    info: dict = field(default_factory=dict)
    points: list[Controller] = field(default_factory=list)
    schedule_ms: list[float] = field(default_factory=list)

    @property
    def order(self) -> int:
        return int(self.A.shape[0])

    @property
    def scheduled(self) -> bool:
        return bool(self.points)

    def at(self, speed_ms: float) -> Controller:
        """The controller at flight speed ``speed_ms`` (Eq. S1; itself if not scheduled)."""
        if not self.scheduled:
            return self
        V, sp = float(speed_ms), self.schedule_ms
        if V <= sp[0]:
            return self.points[0]
        if V >= sp[-1]:
            return self.points[-1]
        i = int(np.searchsorted(sp, V, side="right")) - 1
        w = (V - sp[i]) / (sp[i + 1] - sp[i])
        if w <= 1e-12:
            return self.points[i]
        lo, hi = self.points[i], self.points[i + 1]
        A2, B2, C2, D2 = hi.resampled(lo.dt)
        info = {**self.info, "schedule_point_ms": [sp[i], sp[i + 1]], "schedule_weight": w}
        rest = (lo.dt, list(self.input_names), list(self.output_names), self.design, info)
        D = (1 - w) * lo.D + w * D2
        if _same(lo.A, A2) and _same(lo.C, C2):  # the blend of (S1) is the blended B, D
            return Controller(lo.A, (1 - w) * lo.B + w * B2, lo.C, D, *rest)
        A = scipy.linalg.block_diag(lo.A, A2)
        return Controller(A, np.vstack([lo.B, B2]), np.hstack([(1 - w) * lo.C, w * C2]), D, *rest)

    def rate_ratio(self, dt: float) -> int | None:
        """N when the controller's dt is N plant steps ``dt`` (an integer N >= 1, to 1e-9
        relative): the controller can run at its own rate; None: only re-sampled."""
        N = round(self.dt / dt)
        return int(N) if N >= 1 and abs(N * dt - self.dt) <= 1e-9 * self.dt else None

    def own_rate_at(self, speed_ms: float) -> Controller:
        """The controller at ``speed_ms`` at its own rate there: a schedule whose points were
        designed on one lattice (dt_i V_i = ds the same for all, to 1e-9) runs at that lattice's
        step ds / V, the blend of Eq. S1 re-sampled to it (Tustin, as ``at`` does its points);
        else ``at(speed_ms)`` as it is."""
        c = self.at(speed_ms)
        ds = [p.dt * v for p, v in zip(self.points, self.schedule_ms, strict=True)]
        if not ds or max(ds) - min(ds) > 1e-9 * max(ds):
            return c
        dt = ds[0] / float(speed_ms)
        if abs(dt - c.dt) <= 1e-12 * c.dt:
            return c
        rest = (list(c.input_names), list(c.output_names), c.design, dict(c.info))
        return Controller(*c.resampled(dt), dt, *rest)

    def resampled(self, dt: float) -> tuple[NDArray, NDArray, NDArray, NDArray]:
        """(A, B, C, D) at sample time ``dt`` by Tustin through the continuous equivalent."""
        if self.scheduled:
            raise CaseError("controller", "scheduled on speed_ms", "Controller.at(speed_ms) first")
        if self.order == 0 or abs(dt - self.dt) <= 1e-12 * self.dt:
            return self.A, self.B, self.C, self.D
        I = np.eye(self.order)
        Mi = np.linalg.inv(self.A + I)  # no pole at z = -1 (refused at design)
        T = self.dt
        Ac = (2 / T) * Mi @ (self.A - I)  # inverse of the bilinear map with step T
        Bc = (2 / T) * Mi @ self.B
        Cc = 2 * self.C @ Mi
        Dc = self.D - self.C @ Mi @ self.B
        Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((Ac, Bc, Cc, Dc), dt, method="bilinear")
        return Ad, Bd, Cd, Dd

    def save(self, path: str | Path) -> list[Path]:
        """Write ``path``.npz and ``path``.mat: A, B, C, D, dt, names, design, info (JSON);
        a scheduled controller also ``schedule_ms`` and point i as ``p<i>_A`` ... ``p<i>_dt``."""
        extra = {"schedule_ms": np.array(self.schedule_ms, float)} if self.scheduled else {}
        for i, p in enumerate(self.points):
            extra.update({f"p{i}_{k}": getattr(p, k) for k in "ABCD"})
            extra[f"p{i}_dt"] = np.array(p.dt)
        return save_npz_mat(
            path,
            {
                **extra,
                "A": self.A,
                "B": self.B,
                "C": self.C,
                "D": self.D,
                "dt": np.array(self.dt),
                "input_names": np.array(self.input_names, dtype=object),
                "output_names": np.array(self.output_names, dtype=object),
                "design": np.array(self.design),
                "info_json": np.array(json.dumps(self.info)),
            },
        )


def _same(X: NDArray, Y: NDArray) -> bool:
    """X == Y to the round-off of the Tustin maps' composition (relative 1e-9)."""
    scale = max(1.0, float(np.max(np.abs(X)))) if X.size else 1.0
    return X.shape == Y.shape and bool(np.allclose(X, Y, rtol=0.0, atol=1e-9 * scale))


def load_controller(path: str | Path) -> Controller:
    """Read a controller written by :meth:`Controller.save` (the .npz; no pickle)."""
    p = Path(path)
    p = p if p.suffix == ".npz" else p.with_suffix(".npz")
    if not p.is_file():
        raise CaseError("--controller", str(path), "a controller .npz written by flexwing control")
    note_read(p)  # an input: an --overwrite of its folder never moves it
    try:
        d = np.load(p, allow_pickle=False)
        names = ([str(s) for s in d["input_names"]], [str(s) for s in d["output_names"]])
        info = json.loads(str(d["info_json"]))
        sched = [float(v) for v in d["schedule_ms"]] if "schedule_ms" in d.files else []
        points = [
            Controller(
                *(d[f"p{i}_{k}"] for k in "ABCD"),
                float(d[f"p{i}_dt"]),
                *names,
                str(d["design"]),
                info,
            )
            for i in range(len(sched))
        ]
        return Controller(
            d["A"],
            d["B"],
            d["C"],
            d["D"],
            float(d["dt"]),
            [str(s) for s in d["input_names"]],
            [str(s) for s in d["output_names"]],
            str(d["design"]),
            info,
            points,
            sched,
        )
    except (KeyError, ValueError, OSError) as exc:
        raise CaseError("--controller", str(path), f"a flexwing controller .npz ({exc})") from exc
