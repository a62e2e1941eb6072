"""crossings.secant_bracket (issue 19): the crossing bracketed to the tolerance as by bisection,
in fewer roots (each root of a trimmed study is a trim and a model)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from flexwing.analysis.crossings import bisect, secant_bracket


@dataclass
class _Root:
    lam: complex


def _counted(re_of_V):
    calls = []

    def root_at(j, Va, pa, Vb):
        calls.append(Vb)
        return _Root(complex(re_of_V(Vb), 20.0))

    return root_at, calls


def _unstable(lam: complex) -> bool:
    return lam.real > 0


@pytest.mark.parametrize(
    "re_of_V, root",
    [
        (lambda V: 0.3 * (V - 40.37) + 0.02 * (V - 40.37) ** 2, 40.37),  # onset, smooth
        (lambda V: np.tanh(4.0 * (80.93 - V)), 80.93),  # restabilisation, strongly curved
    ],
)
def test_secant_bracket_brackets_the_crossing_to_the_tolerance_in_fewer_roots(re_of_V, root):
    tol = 0.1
    Va, Vb = np.floor(root / 2) * 2, np.floor(root / 2) * 2 + 2
    pa, pb = _Root(complex(re_of_V(Va), 20.0)), _Root(complex(re_of_V(Vb), 20.0))
    at_b = _unstable(pb.lam)
    sec, n_sec = _counted(re_of_V)
    V_s, qa, qb = secant_bracket(sec, _unstable, 0, Va, pa, Vb, pb, at_b, tol)
    bis, n_bis = _counted(re_of_V)
    V_b, _, _ = bisect(bis, _unstable, 0, Va, pa, Vb, pb, at_b, tol)
    # both brackets are at most tol wide and hold the root: midpoints within tol / 2 of it
    assert abs(V_s - root) <= 0.5 * tol and abs(V_b - root) <= 0.5 * tol
    assert _unstable(qb.lam) == at_b and _unstable(qa.lam) != at_b
    assert len(n_sec) < len(n_bis)
