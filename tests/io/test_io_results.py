"""HDF5 results: every result type round-trips exactly; writes are atomic."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import textwrap
from dataclasses import dataclass, field

import h5py
import numpy as np
import pytest

import flexwing
from flexwing.cases import get_case
from flexwing.io import results
from flexwing.io.results import (
    ResultFileError,
    load_aircraft,
    load_parameters,
    load_result,
    read_metadata,
    save_result,
)
from flexwing.model.parts import (
    Aircraft,
    ControlSurface,
    LiftingSurface,
    LumpedMass,
    NodalLoad,
    beam_from_table,
    build_structure,
    sectional_mass,
    sectional_stiffness,
)
from flexwing.structure.modal import ModalResult, modal_analysis
from flexwing.structure.static import StaticResult, solve_static


def assert_same(a, b, where="value"):
    """Recursive exact equality: same types, arrays equal in dtype, shape and every bit."""
    assert type(a) is type(b), f"{where}: {type(a).__name__} != {type(b).__name__}"
    if dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"), where
    elif isinstance(a, dict):
        assert list(a) == list(b), where
        for k in a:
            assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{where}[{k}]")
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def small_aircraft(clamped=True) -> Aircraft:
    """A wing with every kind of part: lumped mass, dead and follower loads, a lifting surface
    with twist and a control surface, parameters of several types."""
    S = sectional_stiffness(1e7, 1e6, 1e6, 2e3, 4e3, 1e5)
    wing = beam_from_table(
        "wing",
        (0, 0, 0),
        (0.2, 2.0, 0.0),
        6,
        S,
        sectional_mass(2.0, (0, 0.02, 0), (0.1, 0.01, 0.1)),
    )
    loads = [
        NodalLoad(6, np.array([0.0, 0.0, 3.0])),
        NodalLoad(3, moment_A=np.array([0.1, 0, 0]), follower=True),
    ]
    lm = LumpedMass(4, 0.5, np.array([0.05, 0.0, 0.0]), np.diag([1e-3, 2e-3, 1e-3]))
    structure = build_structure(
        [wing], lumped_masses=[lm], clamped_nodes=[0] if clamped else [], loads=loads
    )
    surface = LiftingSurface(
        "wing",
        nodes=np.arange(7),
        chord=np.full(7, 0.3),
        elastic_axis=np.full(7, 0.4),
        twist=np.linspace(0.02, 0.0, 7),
        control_surfaces=(ControlSurface("aileron", (3, 6), 0.8),),
        chordwise_spacing="cosine",
    )
    params = {"sweep_deg": 5.0, "n": 6, "mirror": False, "name": "small", "tags": ["a", "b"]}
    return Aircraft("small", structure, (surface,), params, "a small test wing")


@pytest.fixture
def aircraft():
    return small_aircraft()


def test_modal_result_round_trips_with_the_aircraft(tmp_path, aircraft):
    res = modal_analysis(aircraft.structure, n_modes=4)
    path = save_result(tmp_path / "modes.h5", res, aircraft, {"n_modes": 4, "sets": ()})
    back = load_result(path)
    assert isinstance(back, ModalResult)
    assert_same(res, back)
    assert_same(aircraft, load_aircraft(path))
    assert load_parameters(path) == {"n_modes": 4, "sets": ()}


def test_free_modal_result_with_rigid_modes_round_trips(tmp_path):
    ac = small_aircraft(clamped=False)
    res = modal_analysis(ac.structure, n_modes=3)
    assert res.n_rigid == 6
    assert_same(res, load_result(save_result(tmp_path / "free.h5", res, ac)))


def test_static_result_round_trips_with_its_beam_state(tmp_path, aircraft):
    res = solve_static(aircraft.structure, n_load_steps=2)
    path = save_result(tmp_path / "static.h5", res, aircraft)
    back = load_result(path)
    assert isinstance(back, StaticResult)
    assert_same(res, back)
    assert back.state.R.shape == (aircraft.structure.n_nodes, 3, 3)  # a working BeamState
    assert load_parameters(path) == {}


def test_builtin_case_round_trips(tmp_path):
    ac = get_case("ricketts-doggett", {"n_elements": 6, "sweep_deg": "15"})
    res = modal_analysis(ac.structure, n_modes=2)
    path = save_result(tmp_path / "rd.h5", res, ac)
    assert_same(ac, load_aircraft(path))


def test_metadata_names_version_and_class(tmp_path, aircraft):
    res = modal_analysis(aircraft.structure, n_modes=2)
    meta = read_metadata(save_result(tmp_path / "m.h5", res, aircraft))
    assert meta["flexwing_version"] == flexwing.__version__
    assert meta["result_class"] == "flexwing.structure.modal:ModalResult"
    assert meta["has_aircraft"] is True
    assert meta["format_version"] == results.FORMAT_VERSION
    assert load_aircraft(save_result(tmp_path / "n.h5", res)) is None


@dataclass(frozen=True)
class Inner:
    label: str
    values: np.ndarray


@dataclass
class Everything:
    """Every kind of value the encoder knows."""

    f: float
    i: int
    b: bool
    c: complex
    s: str
    none: None
    npf: np.float32
    npi: np.int16
    arr_f: np.ndarray
    arr_i: np.ndarray
    arr_b: np.ndarray
    arr_c: np.ndarray
    arr_u: np.ndarray
    arr_empty: np.ndarray
    floats: list
    ints: tuple
    strs: list
    mixed: list
    empty: list
    nested: dict
    int_keys: dict
    inner: Inner
    inners: tuple
    maybe: Inner | None = None
    cached: list = field(default_factory=list, init=False)


def test_generic_dataclass_round_trips_every_supported_type(tmp_path):
    obj = Everything(
        f=1.0 / 3.0,
        i=-(2**40),
        b=True,
        c=1 - 2j,
        s="flapwise bending (97%) é",
        none=None,
        npf=np.float32(0.1),
        npi=np.int16(-7),
        arr_f=np.random.default_rng(1).normal(size=(3, 4, 2)),
        arr_i=np.arange(5, dtype=np.int32),
        arr_b=np.array([True, False]),
        arr_c=np.array([1 + 1j, np.nan + 0j]),
        arr_u=np.array(["a", "bc"]),
        arr_empty=np.zeros((0, 3)),
        floats=[0.1, 0.2, 1e-300],
        ints=(1, 2, 3),
        strs=["x", "y"],
        mixed=[1, 2.0, "3", None, [True], {"k": np.ones(2)}],
        empty=[],
        nested={"a": {"b": [1.5, {"c": ()}]}, "t": (1, "two")},
        int_keys={1: "one", 2.5: "x", "s": 3},
        inner=Inner("in", np.eye(2)),
        inners=(Inner("a", np.zeros(1)), Inner("b", np.ones(1))),
    )
    obj.cached.append(42)
    back = load_result(save_result(tmp_path / "all.h5", obj))
    assert_same(obj, back)
    assert back.cached == [42]


def test_non_dataclass_or_unsupported_values_are_refused(tmp_path):
    with pytest.raises(TypeError, match="dataclass instance"):
        save_result(tmp_path / "x.h5", {"a": 1})
    bad = Inner("bad", np.array([object()], dtype=object))
    with pytest.raises(TypeError, match="object arrays"):
        save_result(tmp_path / "y.h5", bad)
    assert list(tmp_path.iterdir()) == []  # nothing left behind, not even the temporary file


def _failing_writer(monkeypatch, after: int):
    real = results._write_value
    calls = {"n": 0}

    def flaky(parent, name, value):
        calls["n"] += 1
        if calls["n"] > after:
            raise RuntimeError("disk on fire")
        real(parent, name, value)

    monkeypatch.setattr(results, "_write_value", flaky)


def test_a_write_that_fails_midway_leaves_no_file(tmp_path, monkeypatch, aircraft):
    res = modal_analysis(aircraft.structure, n_modes=2)
    _failing_writer(monkeypatch, after=10)
    with pytest.raises(RuntimeError, match="disk on fire"):
        save_result(tmp_path / "modes.h5", res, aircraft)
    assert list(tmp_path.iterdir()) == []


def test_a_write_that_fails_midway_keeps_the_previous_file(tmp_path, monkeypatch, aircraft):
    res = modal_analysis(aircraft.structure, n_modes=2)
    path = save_result(tmp_path / "modes.h5", res, aircraft, {"run": 1})
    before = path.read_bytes()
    _failing_writer(monkeypatch, after=25)
    with pytest.raises(RuntimeError):
        save_result(path, res, aircraft, {"run": 2})
    assert path.read_bytes() == before
    assert load_parameters(path) == {"run": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["modes.h5"]


def test_a_process_killed_midway_never_leaves_a_valid_looking_target(tmp_path):
    """The writer process dies (os._exit, no cleanup) in the middle of writing."""
    target = tmp_path / "modes.h5"
    script = textwrap.dedent(
        f"""
        import os
        from flexwing.io import results
        from flexwing.cases import get_case
        from flexwing.structure.modal import modal_analysis

        ac = get_case("ricketts-doggett", {{"n_elements": 4}})
        res = modal_analysis(ac.structure, n_modes=2)
        real, n = results._write_value, [0]
        def dying(parent, name, value):
            n[0] += 1
            if n[0] > 30:
                parent.file.flush()
                os._exit(3)
            real(parent, name, value)
        results._write_value = dying
        results.save_result({str(target)!r}, res, ac)
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert proc.returncode == 3, proc.stderr
    assert not target.exists()
    leftovers = list(tmp_path.iterdir())
    assert leftovers and all(p.name.startswith(".modes.h5.") for p in leftovers)
    for p in leftovers:  # the half-written temporary file is recognisably incomplete
        with pytest.raises(ResultFileError):
            load_result(p)


def test_incomplete_or_foreign_files_are_refused(tmp_path):
    junk = tmp_path / "junk.h5"
    junk.write_bytes(b"not hdf5 at all")
    with pytest.raises(ResultFileError, match="not a readable HDF5"):
        load_result(junk)
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["x"] = 1.0
    with pytest.raises(ResultFileError, match="not a complete flexwing result"):
        load_result(other)


def test_unknown_result_class_is_a_clear_error(tmp_path, aircraft):
    res = modal_analysis(aircraft.structure, n_modes=2)
    path = save_result(tmp_path / "m.h5", res)
    with h5py.File(path, "r+") as f:
        f["result"].attrs["class"] = "flexwing.nowhere:Missing"
    with pytest.raises(ResultFileError, match="cannot be found"):
        load_result(path)
    with h5py.File(path, "r+") as f:
        f["result"].attrs["class"] = "os:getcwd"
    with pytest.raises(ResultFileError, match="not a dataclass"):
        load_result(path)
    with h5py.File(path, "r+") as f:
        f["result"].attrs["class"] = "some_module_never_imported_here:Thing"
    with pytest.raises(ResultFileError, match="import 'some_module_never_imported_here'"):
        load_result(path)


def test_saving_creates_the_directory(tmp_path, aircraft):
    res = modal_analysis(aircraft.structure, n_modes=2)
    path = save_result(tmp_path / "a" / "b" / "m.h5", res)
    assert path.exists() and os.path.getsize(path) > 0
