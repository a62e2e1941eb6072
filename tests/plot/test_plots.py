"""Figures: the PNG files exist and are non-trivial images."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("matplotlib")

import matplotlib.image as mpimg  # noqa: E402

from flexwing.cases import get_case  # noqa: E402
from flexwing.model.parts import NodalLoad  # noqa: E402
from flexwing.plot import plot_mode_shapes, plot_static  # noqa: E402
from flexwing.plot.modes import default_modes, mode_amplitude, mode_title  # noqa: E402
from flexwing.plot.style import LABELS, label  # noqa: E402
from flexwing.structure.modal import modal_analysis  # noqa: E402
from flexwing.structure.static import solve_static  # noqa: E402


def assert_real_image(path, min_bytes=10_000):
    assert path.exists() and path.stat().st_size > min_bytes
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 200 and img.shape[1] > 200
    rgb = img[..., :3].reshape(-1, 3)
    assert np.ptp(rgb, axis=0).max() > 0.5  # not a single colour
    assert len(np.unique(rgb.round(2), axis=0)) > 20  # lines, text and colour maps, not a blank


@pytest.fixture(scope="module")
def aircraft():
    return get_case("ricketts-doggett", {"n_elements": 10, "sweep_deg": "30"})


def test_mode_shape_grid(tmp_path, aircraft):
    res = modal_analysis(aircraft.structure, n_modes=5)
    path = plot_mode_shapes(aircraft.structure, res, n=4, path=tmp_path / "modes.png")
    assert path == tmp_path / "modes.png"
    assert_real_image(path)
    tall = mpimg.imread(path).shape
    one = mpimg.imread(plot_mode_shapes(aircraft.structure, res, 1, tmp_path / "one.png")).shape
    assert tall[0] > 2.5 * one[0]  # one row per mode


def test_mode_shapes_of_a_free_structure_skip_the_rigid_modes(tmp_path, aircraft):
    free = replace(aircraft.structure, clamped_nodes=())
    res = modal_analysis(free, n_modes=2)
    assert default_modes(res, 4) == [6, 7]
    assert "Hz" in mode_title(res, 6) and res.descriptions[6] in mode_title(res, 6)
    assert_real_image(plot_mode_shapes(free, res, 4, tmp_path / "free.png"))


def test_mode_amplitude_draws_a_visible_shape(aircraft):
    res = modal_analysis(aircraft.structure, n_modes=3)
    s = aircraft.structure
    extent = np.ptp(s.node_pos_A, axis=0).max()
    for j in range(3):
        d = res.shapes[:, j].reshape(-1, 6) * mode_amplitude(s, res.shapes[:, j])
        assert np.abs(d[:, :3]).max() <= 0.15 * extent * (1 + 1e-12)
        assert max(np.abs(d[:, :3]).max() / extent, np.abs(d[:, 3:]).max()) > 0.05


def test_static_figure_and_pdf(tmp_path, aircraft):
    s = replace(aircraft.structure, loads=(NodalLoad(10, np.array([0.0, 0.0, 3.0])),))
    res = solve_static(s)
    assert_real_image(plot_static(s, res, tmp_path / "static.png"))
    pdf = plot_static(s, res, tmp_path / "static.pdf", scale=5.0)
    assert pdf.read_bytes()[:4] == b"%PDF"


def test_no_mode_to_plot_is_an_error(tmp_path, aircraft):
    res = modal_analysis(aircraft.structure, n_modes=2)
    with pytest.raises(ValueError, match="no mode"):
        plot_mode_shapes(aircraft.structure, res, path=tmp_path / "x.png", modes=[])


def test_every_label_has_a_unit():
    assert all("(" in label(k) and label(k).endswith(")") for k in LABELS)


def _fake_flutter(shift: float, onset: float | None) -> dict:
    """A flutter JSON dict with two branches over five speeds (one absent at the first)."""
    V = np.linspace(20.0, 60.0, 5)
    re = [[None, *(shift + 0.1 * (V[1:] - 40.0)).tolist()], (-2.0 - 0.05 * V).tolist()]
    im = [(2 * np.pi * (4.0 - 0.02 * V)).tolist(), (2 * np.pi * (9.0 + 0 * V)).tolist()]
    ins = [] if onset is None else [{"speed_ms": onset, "frequency_hz": 3.2}]
    return {
        "root_locus": {"speeds_ms": V.tolist(), "real": re, "imag": im},
        "flutter_speed_ms": onset,
        "flutter_frequency_hz": None if onset is None else 3.2,
        "instabilities": ins,
    }


def test_root_locus_overlay_of_synthetic_cases(tmp_path):
    from flexwing.plot.flutter import plot_root_locus_overlay

    cases = [
        ("a", _fake_flutter(0.0, 40.0)),
        ("b", _fake_flutter(-1.0, 50.0)),
        ("c", _fake_flutter(-3.0, None)),
    ]
    fig = plot_root_locus_overlay(cases, tmp_path / "overlay.png", f_max_hz=12.0)
    assert_real_image(tmp_path / "overlay.png")
    ax = fig.axes[0]
    assert [t.get_text().split(":")[0] for t in ax.get_legend().get_texts()] == ["a", "b", "c"]
    assert ax.get_ylim() == (0.0, 12.0)
    assert sorted(t.get_text() for t in ax.texts) == ["40 m/s", "50 m/s"]  # the onsets marked
    with pytest.raises(ValueError):
        plot_root_locus_overlay([])


def test_flutter_overlay_cli_writes_one_figure_and_the_cases(tmp_path):
    """``flutter sfw --free --overlay mass_span_fraction=0.1,0.3`` on a coarse, short run."""
    import json

    from click.testing import CliRunner

    from flexwing.cli import main

    args = ["flutter", "sfw", "--free", "--speeds", "36,44", "--n-modes", "4"]
    args += ["--wake-chords", "2", "--set", "n_elements=10", "--set", "m_chordwise=4"]
    args += ["--overlay", "mass_span_fraction=0.1,0.3", "--out", str(tmp_path), "--json"]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    data = json.loads(r.output)
    assert [c["overlay"] for c in data["cases"]] == [
        {"mass_span_fraction": 0.1},
        {"mass_span_fraction": 0.3},
    ]
    for key in ("flutter_speed_ms", "flutter_frequency_hz", "instabilities"):
        assert data[key] == data["cases"][0][key]
    loci = [c["root_locus"]["real"] for c in data["cases"]]
    assert loci[0] != loci[1]  # the lumped masses moved: other roots
    assert_real_image(tmp_path / "root_locus_overlay.png")
    for v in ("0.1", "0.3"):
        assert_real_image(tmp_path / f"mass_span_fraction_{v}" / "root_locus.png")
    assert json.loads((tmp_path / "flutter.json").read_text())["overlay"]["values"] == [0.1, 0.3]
