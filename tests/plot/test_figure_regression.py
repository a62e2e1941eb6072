"""Figure regression: each figure kind renders, its axes carry labels with units, its branches
have distinct colours (read back from the artists) and its crossings are marked and labelled."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from matplotlib.colors import to_rgba  # noqa: E402

from flexwing.analysis.flutter import FlutterResult, Instability  # noqa: E402
from flexwing.plot.flutter import plot_root_locus, plot_vf, plot_vg  # noqa: E402

N_BRANCHES = 14  # more than a 10-colour cycle: colours must still be distinct


def _instability(branch, speed, f_hz, kind="flutter", onset="crossing", bracket=None):
    return Instability(
        branch, speed, f_hz, None, -0.05, speed or 60.0, f"mode {branch} / torsion", {},
        kind=kind, onset=onset, onset_bracket_ms=bracket,
    )  # fmt: skip


@pytest.fixture(scope="module")
def result() -> FlutterResult:
    """A synthetic root locus: branch k at 5 (k + 1) Hz losing damping with speed; branch 1
    crosses at 80 m/s, branch 2 is unstable from the first speed, a real root diverges at 110
    m/s; the top branch is unresolved (NaN) below 70 m/s."""
    V = np.linspace(60.0, 120.0, 13)
    f = 5.0 * (np.arange(N_BRANCHES) + 1)
    zeta = 0.02 + 0.0 * V[:, None] + np.zeros(N_BRANCHES)
    zeta[:, 1] = 0.02 - 0.001 * (V - 60.0)  # through zero at 80 m/s
    zeta[:, 2] = -0.01
    w = 2 * np.pi * f
    lam = -zeta * w + 1j * w * np.sqrt(1 - zeta**2)
    lam[V < 70.0, -1] = complex(np.nan, np.nan)
    ins = [
        _instability(1, 80.0, 10.0),
        _instability(2, None, 15.0, onset="first_speed", bracket=(None, 60.0)),
        _instability(-1, 110.0, 0.0, kind="divergence"),
    ]
    names = [f"branch {k}" for k in range(N_BRANCHES)]
    return FlutterResult(V, 1.0, lam, names, ins, 80.0, 10.0, "mode 1", 110.0, 6050.0)


def _drawn(fig):
    fig.canvas.draw()
    return fig


def _branch_lines(ax):
    return [ln for ln in ax.get_lines() if not ln.get_label().startswith("_")]


def _has_unit(text: str) -> bool:
    return "(" in text and text.rstrip().endswith(")")


@pytest.mark.parametrize("plot", [plot_vg, plot_vf])
def test_vg_vf_branches_distinct_crossings_marked_legend_outside(result, plot):
    fig = _drawn(plot(result))
    ax = fig.axes[0]
    assert _has_unit(ax.get_xlabel()) and _has_unit(ax.get_ylabel())
    lines = _branch_lines(ax)
    assert len(lines) == N_BRANCHES
    styles = {(to_rgba(ln.get_color()), ln.get_linestyle()) for ln in lines}
    assert len({s[0] for s in styles}) == N_BRANCHES  # one colour per branch
    heavy = [ln for ln in lines if "unstable" in ln.get_label()]
    assert {ln.get_label().split(" (")[0] for ln in heavy} == {"branch 1", "branch 2"}
    assert min(ln.get_linewidth() for ln in heavy) > max(
        ln.get_linewidth() for ln in lines if ln not in heavy
    )
    marks = [ln for ln in ax.get_lines() if ln.get_gid() == "crossing"]
    assert len(marks) == len(result.instabilities)
    labels = [t.get_text() for t in ax.texts if t.get_gid() == "crossing-label"]
    assert any("80.0 m/s" in t and "10.0 Hz" in t and "mode 1" in t for t in labels)
    assert any("below 60 m/s" in t for t in labels)  # the unbracketed onset says so
    assert any(t.startswith("divergence 110.0 m/s") for t in labels)
    legend = ax.get_legend()
    r = fig.canvas.get_renderer()
    assert legend.get_window_extent(r).x0 >= ax.get_window_extent(r).x1  # outside the axes


@pytest.fixture(scope="module")
def crowded(result) -> FlutterResult:
    """Onsets that share a speed: four branches unstable at the first speed (60 m/s), two
    flutter onsets 1 m/s apart and a divergence next to them."""
    from dataclasses import replace

    ins = [_instability(b, None, 5.0 * (b + 1), onset="first_speed", bracket=(None, 60.0))
           for b in (2, 3, 4, 5)]  # fmt: skip
    ins += [_instability(6, 80.0, 35.0), _instability(7, 81.0, 40.0),
            _instability(-1, 82.0, 0.0, kind="divergence")]  # fmt: skip
    return replace(result, instabilities=ins)


def _label_boxes(fig):
    """Display boxes of the crossing labels (their rounded frames, text inside), rendered."""
    r = fig.canvas.get_renderer()
    return [t.get_bbox_patch().get_window_extent(r)
            for a in fig.axes for t in a.texts if t.get_gid() == "crossing-label"]  # fmt: skip


def overlapping_pairs(boxes) -> list[tuple[int, int]]:
    """Index pairs of the boxes that overlap."""
    return [(i, j) for i in range(len(boxes)) for j in range(i + 1, len(boxes))
            if boxes[i].overlaps(boxes[j])]  # fmt: skip


@pytest.mark.parametrize("plot", [plot_vg, plot_vf, plot_root_locus])
def test_crossing_labels_never_overlap(crowded, plot, tmp_path):
    """Seven onsets at nearly one speed: every label drawn, no two label boxes overlap and
    each is tied to its point by a leader line (read back after the figure is saved)."""
    fig = plot(crowded, tmp_path / "f.png")
    fig.canvas.draw()
    boxes = _label_boxes(fig)
    assert len(boxes) == len(crowded.instabilities)
    assert overlapping_pairs(boxes) == []
    labels = [t for a in fig.axes for t in a.texts if t.get_gid() == "crossing-label"]
    assert all(t.arrow_patch is not None for t in labels)  # the leader lines


def test_vg_damping_clip_is_stated(result):
    ax = _drawn(plot_vg(result)).axes[0]
    lo, hi = ax.get_ylim()
    assert hi <= 0.15 and lo == -hi
    assert any("clipped" in t.get_text() for t in ax.texts if t.get_gid() == "clip-note")


def test_root_locus_band_from_the_structural_branches(result):
    fig = _drawn(plot_root_locus(result))
    ax, full = fig.axes[:2]
    for a in (ax, full):
        assert _has_unit(a.get_xlabel())
    assert _has_unit(ax.get_ylabel())
    # band: the unstable branches 1, 2 and the lowest three (up to 15 Hz), times 1.3
    assert ax.get_ylim()[1] == pytest.approx(1.3 * 15.0, rel=0.02)
    assert full.get_ylim()[1] > 5 * N_BRANCHES  # the full range in the second panel
    stars = [ln for ln in ax.get_lines() if ln.get_gid() == "crossing"]
    assert len(stars) == len(result.instabilities)
    assert all(ln.get_xdata()[0] == 0.0 for ln in stars)  # on the imaginary axis
    cbar = [a for a in fig.axes if a.get_ylabel() == "flow speed (m/s)"]
    assert cbar  # the speed colour bar


def test_root_locus_band_can_be_given(result, tmp_path):
    fig = plot_root_locus(result, tmp_path / "rl.png", f_max_hz=25.0, title="free flight")
    assert (tmp_path / "rl.png").stat().st_size > 10_000
    assert fig.axes[0].get_ylim()[1] == 25.0 and fig.axes[0].get_title(loc="left") == "free flight"


def test_mode_figure_names_rigid_content_key_and_equal_aspect(tmp_path):
    """The SFW's free-free modes: paper-style names, frequency and rigid-body content in each
    title, 'elastic mode k of n' without the rigid modes, a key, equal 3-D scales."""
    from flexwing.cases import get_case
    from flexwing.plot.modes import mode_figure
    from flexwing.structure.modal import modal_analysis

    ac = get_case("sfw", {"n_elements": 10})
    res = modal_analysis(ac.structure, n_modes=3)
    fig = mode_figure(ac.structure, res, n=2)
    fig.canvas.draw()
    titles = [a.get_title(loc="left") for a in fig.axes if a.name == "3d"]
    n_elastic = len(res.frequencies_hz) - res.n_rigid
    assert titles[0].startswith(f"elastic mode 1 of {n_elastic}: 1sfb, ")
    assert "Hz" in titles[0] and "rigid-body content" in titles[0] and "rad" in titles[0]
    assert "rigid-body modes" in fig.get_suptitle()
    key = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert any("undeformed" in k for k in key) and any("chord" in k for k in key)
    assert len(key) == 3
    for a in (a for a in fig.axes if a.name == "3d"):  # box proportional to the limits
        spans = np.array([np.ptp(a.get_xlim()), np.ptp(a.get_ylim()), np.ptp(a.get_zlim())])
        np.testing.assert_allclose(a.get_box_aspect() / a.get_box_aspect().max(),
                                   spans / spans.max(), rtol=1e-6)  # fmt: skip


def _gids(fig) -> set[str]:
    return {c.get_gid() for a in fig.axes for c in a.collections if c.get_gid()}


@pytest.mark.parametrize("with_surfaces", [True, False])
def test_mode_figure_draws_the_lattice_its_key_names(with_surfaces):
    """With the case's lifting surfaces the lattice is drawn (3-D and plan view), moved with the
    mode through the beam-to-lattice attachment; the key names it exactly when it is drawn
    (a structure alone: no lattice, no lattice in the key). Was: never drawn."""
    from flexwing.cases import get_case
    from flexwing.plot.modes import lattice_grids, mode_figure
    from flexwing.structure.modal import modal_analysis

    ac = get_case("sfw", {"n_elements": 10, "m_chordwise": 3})
    res = modal_analysis(ac.structure, n_modes=2)
    surfaces = ac.surfaces if with_surfaces else ()
    fig = mode_figure(ac.structure, res, n=1, surfaces=surfaces)
    fig.canvas.draw()
    key = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    drawn = "lattice" in _gids(fig)
    assert drawn == with_surfaces
    assert any("lattice" in k for k in key) == drawn
    assert any("undeformed lattice" in k for k in key) == ("lattice-undeformed" in _gids(fig))
    if with_surfaces:  # both panels, and the grid moved off the reference by the mode
        assert sum(c.get_gid() == "lattice" for a in fig.axes for c in a.collections) == 2
        ref, moved = lattice_grids(ac.structure, surfaces, np.asarray(res.shapes)[:, 6], 1.0)
        assert np.abs(moved[0] - ref[0]).max() > 0


def test_sweep_axes_are_labelled_from_the_names():
    xr = pytest.importorskip("xarray")
    from flexwing.sweep import sweep_figure

    ds = xr.Dataset(
        {
            "status": (("sweep_deg",), np.array(["ok", "ok"])),
            "frequencies_hz": (("sweep_deg", "mode"), np.array([[1.0, 2.0], [1.5, 2.5]])),
        },
        coords={"sweep_deg": [0.0, 15.0]},
    )
    ax = sweep_figure(ds, "frequencies_hz").axes[0]
    assert ax.get_xlabel() == "sweep (deg)"
    assert ax.get_ylabel() == "1st frequency (Hz)"


@pytest.mark.parametrize(
    "name, text",
    [("sweep_deg", "sweep (deg)"), ("flutter_speed_ms", "flutter speed (m/s)"),
     ("mass_span_fraction", "mass span fraction (-)"), ("q_divergence_pa", "q divergence (Pa)"),
     ("cg_percent_root_chord", "cg (% root chord)"), ("n_elements", "n elements"),
     ("frequency_1_hz", "1st frequency (Hz)"), ("frequency_12_hz", "12th frequency (Hz)")],
)  # fmt: skip
def test_quantity_labels(name, text):
    from flexwing.model.units import quantity_label

    assert quantity_label(name) == text


def _labelled_axes(fig):
    """The data axes of a figure (colour bars and 3-D axes included), drawn."""
    fig.canvas.draw()
    return [a for a in fig.axes if a.get_xlabel() or a.get_ylabel()]


def test_static_figure_axes_have_units():
    from dataclasses import replace

    from flexwing.cases import get_case
    from flexwing.model.parts import NodalLoad
    from flexwing.plot.static import static_figure
    from flexwing.structure.static import solve_static

    ac = get_case("ricketts-doggett", {"n_elements": 6})
    s = replace(ac.structure, loads=(NodalLoad(6, np.array([0.0, 0.0, 3.0])),))
    axes = _labelled_axes(static_figure(s, solve_static(s)))
    assert len(axes) >= 4
    for a in axes:
        for text in (a.get_xlabel(), a.get_ylabel()):
            assert not text or "(" in text, text


def test_divergence_fit_axes_have_units_and_both_q_d_marked():
    from flexwing.analysis.divergence import divergence
    from flexwing.cases import get_case
    from flexwing.plot.divergence import plot_divergence_fit

    ac = get_case("ricketts-doggett", {"n_elements": 4, "m_chordwise": 2})
    fig = plot_divergence_fit(divergence(ac, alphas_deg=(0.5, 1.0)))
    for a in _labelled_axes(fig):
        assert _has_unit(a.get_xlabel()) and _has_unit(a.get_ylabel())
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert "q_D (DI)" in labels and "q_D (linear)" in labels


def test_overlay_root_loci_cases_distinct_and_onsets_starred(result):
    from flexwing.plot.flutter import plot_root_locus_overlay

    out = result.to_dict()
    other = {**out, "flutter_speed_ms": None, "instabilities": [], "unstable_at_first_speed": False}
    fig = _drawn(plot_root_locus_overlay([("a", out), ("b", other)], f_max_hz=40.0))
    ax = fig.axes[0]
    assert _has_unit(ax.get_xlabel()) and _has_unit(ax.get_ylabel())
    texts = [t.get_text() for t in ax.get_legend().get_texts()]
    assert texts[0].startswith("a: onset 80.0 m/s") and texts[1] == "b: no onset"
    assert any(110 in c.get_sizes() for c in ax.collections)  # case a's onset, a large star


def test_labels_that_do_not_fit_the_axes_are_stacked_below_without_overlap():
    """Forty labels on one point of a small axes: the ones with no room inside go under the
    figure, still apart."""
    from flexwing.plot.labels import Label, place_labels
    from flexwing.plot.style import new_figure

    fig = new_figure(3.0, 2.0)
    ax = fig.subplots()
    ax.plot([0, 1], [0, 1])
    place_labels(ax, [Label(f"label {k}\nsecond line", (0.5, 0.5)) for k in range(40)])
    fig.canvas.draw()
    boxes = _label_boxes(fig)
    assert len(boxes) == 40 and overlapping_pairs(boxes) == []


def test_a_free_flight_label_names_its_branch_as_the_legend():
    """'flight dynamics (phugoid) below 20 m/s ...': the legend's name, the coordinates after."""
    from flexwing.analysis.free_flight import FreeInstability
    from flexwing.plot.flutter import onset_text

    ins = FreeInstability(
        0, None, 0.1, None, -0.03, 20.0, "rigid heave / rigid fore-aft", {},
        kind="flight dynamics", onset="first_speed", onset_bracket_ms=(None, 20.0),
        branch_name="phugoid", mode="rigid heave",
    )  # fmt: skip
    text = onset_text(ins)
    assert text.startswith("flight dynamics (phugoid) below 20 m/s") and "rigid heave /" in text
