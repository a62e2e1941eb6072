"""The segment-list normal wash sums each column's terms gathered by spans
(``biot_savart._column_spans``): every signed entry of the scatter, each column's in the
scatter's order (segment, then ring slot), so the sums equal the plain scatter's bit for bit
(``tests/aero/test_ring_runs.py`` compares the matrices)."""

import numpy as np
import pytest
from tests.aero.test_ring_runs import CASES, case

from flexwing.aero.biot_savart import _column_spans
from flexwing.aero.lattice import ring_segments, with_images


def span_terms(spans, term_seg, term_sign) -> dict[int, list[tuple[int, float]]]:
    """Column -> its (segment, sign) terms in the order the spans add them."""
    out = {}
    for c0, n, d, f in spans:
        for t in range(n):
            out[int(c0 + t)] = [(int(term_seg[f + k] + t), float(term_sign[f + k]))
                                for k in range(d)]  # fmt: skip
    return out


@pytest.mark.parametrize("name, mirror", CASES)
def test_spans_give_each_column_its_terms_in_scatter_order(name, mirror, rng):
    _, _, segs, n_cols = case(rng, mirror)
    spans, term_seg, term_sign = _column_spans(segs.ring, segs.sign, n_cols)
    assert list(spans[:, 0]) == list(np.cumsum(np.concatenate([[0], spans[:-1, 1]])))
    assert spans[:, 1].sum() == n_cols  # every column once, in order
    expected = {c: [] for c in range(n_cols)}
    for s, c in zip(*np.nonzero(segs.sign), strict=True):  # s, then slot: the scatter's order
        expected[int(segs.ring[s, c])].append((int(s), float(segs.sign[s, c])))
    assert span_terms(spans, term_seg, term_sign) == expected


def test_a_wake_is_one_span_of_four_terms_a_chordwise_row():
    zw = np.zeros((161, 65, 3))
    zw[..., 0], zw[..., 1] = np.arange(161)[:, None], np.arange(65)[None, :]
    segs = with_images(ring_segments(zw), False)
    spans, term_seg, _ = _column_spans(segs.ring, segs.sign, 160 * 64)
    assert len(spans) == 160
    assert (spans[:, 1] == 64).all() and (spans[:, 2] == 4).all()
    assert len(term_seg) == np.count_nonzero(segs.sign)


def test_columns_no_segment_reaches_are_one_span_of_no_terms():
    zw = np.zeros((3, 4, 3))
    zw[..., 0], zw[..., 1] = np.arange(3)[:, None], np.arange(4)[None, :]
    segs = ring_segments(zw)  # rings 0..5; columns 6..9 reached by none
    spans, _, _ = _column_spans(segs.ring, segs.sign, 10)
    assert spans[-1].tolist()[:3] == [6, 4, 0]
