"""Step study of the SFW max-min constraints' gradients at the optimum of
examples/tailor_sfw_maxmin.py: |FD / exact - 1| of g_BFF (the BFF pair's first peak) and g_slow
(the least stable slow root at t) in each design variable, central differences of fresh
``branch_peak`` / ``fastest_slow_root`` evaluations of the changed case (its own modes, trims
continued from the optimum's), against Eq. B with the envelope theorem.

    python examples/sfw_maxmin_step_study.py /tmp/sfw_maxmin/tailor_sfw_maxmin.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import tailor_sfw_maxmin as M
from tailor_sfw_masses import MESH, split_masses
from tailor_sfw_maxmin import Constraints, constraint_roots

from flexwing.cases import get_case


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("summary", help="tailor_sfw_maxmin.json of the run")
    ap.add_argument("--steps", type=float, nargs="+", default=[1e-2, 1e-3, 1e-4])
    ap.add_argument("--variables", type=int, nargs="+", default=[1, 0], help="x indices")
    ap.add_argument("--method", default="fd", help="the exact gradient's dA/dp (fd|ift|exact)")
    ap.add_argument("--polish", action="store_true", help="every model's modes refined")
    args = ap.parse_args()
    M.METHOD, M.POLISH = args.method, args.polish
    run = json.loads(open(args.summary).read())
    x, t = np.array(run["x"]), float(run["t"])
    base = split_masses(get_case("sfw", MESH))
    con = Constraints(base, x, Path(args.summary).parent / "trims.pickle")  # seeds the trims
    con.trims_path = None
    s_bff = con.designs[0][2]
    here = con(x, t)
    print(f"x = {x.tolist()}, t = {t}: g = {[i['g_per_s'] for i in here['info']]} /s")
    for i in args.variables:
        exact = [inf["dg_dx"][i] for inf in here["info"]]
        for h in args.steps:
            step = h * max(abs(x[i]), 1.0) if i == 0 else h * x[i]
            g = []
            for sign in (1, -1):
                xs = x.copy()
                xs[i] += sign * step
                tc = con.trim_cache(xs, con.designs[0][1])
                g.append([r.s.real for _, r, _ in constraint_roots(tc, s_bff, t)[0]])
            fd = (np.array(g[0]) - np.array(g[1])) / (2 * step)
            err = [abs(f / e - 1) if e else float("nan") for f, e in zip(fd, exact, strict=True)]
            print(f"x{i} h = {h:g} (step {step:.3g}): FD {np.round(fd, 6).tolist()}, exact "
                  f"{np.round(exact, 6).tolist()}, |FD/exact - 1| = "
                  f"{[f'{e:.1e}' for e in err]}", flush=True)  # fmt: skip


if __name__ == "__main__":
    main()
