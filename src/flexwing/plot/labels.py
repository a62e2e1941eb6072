"""Annotations that never overlap: each label goes to the free place nearest its point, in the
order given, and is tied to its point by a leader line.

A label is measured on the laid-out figure (display pixels), then tried at candidate places
inside the axes: its left or right edge at the point's x, then moved sideways, from the top of
the axes down. The first place (fewest pixels from the point, higher first) that meets no
label already placed and no marked point wins. A label with no free place inside the axes is
stacked under everything drawn, where nothing else is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.transforms import Bbox
from numpy.typing import NDArray

GAP_PX = 4.0  # clear pixels between two labels, and between a label and its point
STEP_PX = 6.0  # spacing of the candidate places
MARK_PX = 6.0  # half size of the square kept free around each marked point


@dataclass(frozen=True)
class Label:
    """One annotation: its text, the point it names (data coordinates) and its colour."""

    text: str
    xy: tuple[float, float]
    colour: tuple | str = "k"


def _boxes(placed: list[Bbox]) -> np.ndarray:
    return np.array([[b.x0, b.y0, b.x1, b.y1] for b in placed]).reshape(-1, 4)


def _free(cand: np.ndarray, w: float, h: float, taken: np.ndarray) -> np.ndarray:
    """Mask of candidate lower-left corners (n, 2) whose w x h box (grown by GAP_PX) meets
    none of the boxes ``taken`` (m, 4)."""
    if not len(taken):
        return np.ones(len(cand), bool)
    x0, y0 = cand[:, :1] - GAP_PX, cand[:, 1:] - GAP_PX
    x1, y1 = x0 + w + 2 * GAP_PX, y0 + h + 2 * GAP_PX
    t = taken[None]
    hit = (x0 < t[..., 2]) & (t[..., 0] < x1) & (y0 < t[..., 3]) & (t[..., 1] < y1)
    return ~hit.any(axis=1)


def _candidates(frame: Bbox, p: NDArray, w: float, h: float, near: bool) -> np.ndarray:
    """Lower-left corners of a w x h box inside ``frame``, best first: nearest the point's x
    and the top of the frame (``near`` False), or nearest the point itself."""
    xs = np.arange(frame.x0 + GAP_PX, frame.x1 - w - GAP_PX + 1e-9, STEP_PX)
    ys = np.arange(frame.y1 - h - GAP_PX, frame.y0 + GAP_PX - 1e-9, -STEP_PX)
    if not xs.size or not ys.size:
        return np.empty((0, 2))
    X, Y = np.meshgrid(xs, ys)
    X, Y = X.ravel(), Y.ravel()
    # the box's nearer edge against the point's x: 0 when an edge sits on it
    dx = np.minimum(np.abs(X - (p[0] + GAP_PX)), np.abs(X + w - (p[0] - GAP_PX)))
    if near:
        cost = np.hypot(dx, np.maximum(np.abs(Y + 0.5 * h - p[1]) - 0.5 * h, 0.0))
    else:
        cost = dx + 0.5 * (frame.y1 - (Y + h))
    return np.column_stack([X, Y])[np.argsort(cost, kind="stable")]


def place_labels(
    ax, labels: list[Label], fontsize: float = 6.5, gid: str = "crossing-label", near=False
):
    """Annotate ``ax`` with ``labels`` so that no two overlap and none covers a labelled point;
    each label has a leader line to its point; stacked from the top of the axes, or (``near``)
    as close to its point as it fits. Returns the annotations."""
    fig = ax.figure
    fig.canvas.draw()  # the layout: labels are placed in the pixels they will be drawn in
    r = fig.canvas.get_renderer()
    frame = ax.get_window_extent(r)
    to_px = ax.transData.transform
    points = np.array([to_px(lab.xy) for lab in labels]).reshape(-1, 2)
    taken = [Bbox.from_extents(p[0] - MARK_PX, p[1] - MARK_PX, p[0] + MARK_PX, p[1] + MARK_PX)
             for p in points if frame.contains(*p)]  # fmt: skip
    out = []
    for lab, p in zip(labels, points, strict=True):
        ann = ax.annotate(
            lab.text, lab.xy, xytext=(0.0, 0.0), textcoords="axes fraction", ha="left",
            va="bottom", fontsize=fontsize, color="k", gid=gid, annotation_clip=False,
            bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": lab.colour, "lw": 0.8,
                  "alpha": 0.9},
            arrowprops={"arrowstyle": "-", "color": lab.colour, "lw": 0.6},
        )  # fmt: skip
        ann.set_in_layout(False)
        w, h, inset = _measure(ann, r)
        cand = _candidates(frame, p, w, h, near)
        ok = _free(cand, w, h, _boxes(taken))
        if ok.any():
            x0, y0 = cand[np.argmax(ok)]
        else:  # no room in the axes: under everything drawn so far
            below = min([b.y0 for b in taken] + [fig.get_tightbbox(r).y0 * fig.dpi])
            x0, y0 = frame.x0, below - GAP_PX - h
        ann.xyann = tuple(ax.transAxes.inverted().transform((x0 + inset[0], y0 + inset[1])))
        taken.append(Bbox.from_bounds(x0, y0, w, h))
        out.append(ann)
    return out


def _measure(ann, renderer) -> tuple[float, float, tuple[float, float]]:
    """Width and height (px) of an annotation's frame, and the offset of its text anchor
    (lower left) inside the frame; drawn once so that the frame has its size."""
    ann.draw(renderer)
    box = ann.get_bbox_patch().get_window_extent(renderer)
    text = ann.get_window_extent(renderer)
    return box.width, box.height, (text.x0 - box.x0, text.y0 - box.y0)
