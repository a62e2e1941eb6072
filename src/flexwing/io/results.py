"""One results format: a result dataclass, its case and its parameters in one HDF5 file
(``/result``, ``/aircraft``, ``/parameters``; root attrs format, format_version,
flexwing_version, result_class, reader, created_utc and complete, written last).

Values are encoded recursively and generically (``_write_member``, its inverse
``_read_value``), so any dataclass of numpy arrays, numbers, strings, None, lists, tuples,
dicts and nested dataclasses round-trips exactly; every member carries attr ``type``:

- numpy array -> dataset (dtype and shape kept), ``ndarray``; numpy scalar -> ``npscalar``;
  bool, int, float, complex, str -> scalar dataset, the Python type's name;
- list or tuple of all-int, all-float or all-str items -> one dataset, ``list`` | ``tuple``;
  any other -> group of members ``"0"``, ``"1"``, ... (attr ``length``);
- dict -> group, ``dict``, its keys in order (JSON) in attr ``keys``; members named by the keys
  (attr ``keyed``) when every key is a str other than ``""`` and ``"."`` without a ``/``, else
  ``"0"``, ``"1"``, ... (format version 1 stored every dict so; both are read);
- dataclass -> group of one member per field, ``dataclass``, attr ``class = "module:QualName"``;
- None -> empty group, ``none``.

A member whose name states its unit (flexwing.model.units) has attr ``units``. docs/results.md
lists the datasets of every file flexwing writes. Writes are atomic (io.atomic: temporary file,
fsync, rename: an interrupted write leaves the previous file or none).
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
import sys
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import numpy as np

import flexwing
from flexwing.errors import FlexwingError
from flexwing.io import history
from flexwing.io.atomic import atomic_path
from flexwing.model.units import unit_of
from flexwing.written import note_read

FORMAT = "flexwing-result"
FORMAT_VERSION = 2  # 2: dicts keyed by name, units attributes, the reader attribute
READABLE_VERSIONS = (1, 2)
READER = "flexwing.io.load_result"

_SCALARS: dict[str, type] = {"bool": bool, "int": int, "float": float, "complex": complex}


class ResultFileError(FlexwingError, ValueError):
    """A file is not a complete flexwing result file, or holds something that cannot be read."""


# ---------------------------------------------------------------------------------------------
# encoding


def class_path(obj_or_cls: Any) -> str:
    """``module:QualName`` of a class or of an instance's class."""
    cls = obj_or_cls if isinstance(obj_or_cls, type) else type(obj_or_cls)
    return f"{cls.__module__}:{cls.__qualname__}"


def _is_plain_number_list(seq: list | tuple) -> bool:
    """A non-empty sequence of Python ints only or of Python floats only (no bools)."""
    if not seq:
        return False
    kinds = {type(v) for v in seq}
    return kinds == {int} or kinds == {float}


def _is_str_list(seq: list | tuple) -> bool:
    return bool(seq) and all(type(v) is str for v in seq)


def _write_value(parent: h5py.Group, name: str, value: Any) -> None:
    """Write ``value`` as member ``name`` of ``parent`` (see the module docstring), with the
    unit its name states as attr ``units``."""
    _write_member(parent, name, value)
    unit = unit_of(name) if not name.isdigit() else None
    if unit is not None and value is not None:
        parent[name].attrs["units"] = unit


def _write_member(parent: h5py.Group, name: str, value: Any) -> None:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        _write_dataclass(parent, name, value)
    elif isinstance(value, np.ndarray):
        _write_array(parent, name, value)
    elif value is None:
        parent.create_group(name).attrs["type"] = "none"
    elif isinstance(value, np.generic):
        parent.create_dataset(name, data=value).attrs["type"] = "npscalar"
    elif type(value) in (bool, int, float, complex):
        parent.create_dataset(name, data=value).attrs["type"] = type(value).__name__
    elif isinstance(value, str):
        parent.create_dataset(name, data=value, dtype=h5py.string_dtype()).attrs["type"] = "str"
    elif isinstance(value, list | tuple):
        _write_sequence(parent, name, value)
    elif isinstance(value, dict):
        _write_dict(parent, name, value)
    else:
        raise TypeError(
            f"cannot store {name!r} of type {type(value).__name__} in a flexwing result file"
        )


def _write_array(parent: h5py.Group, name: str, value: np.ndarray) -> None:
    if value.dtype.kind == "O":
        raise TypeError(f"cannot store {name!r}: object arrays are not supported")
    if value.dtype.kind == "U":
        ds = parent.create_dataset(name, data=value.astype(object), dtype=h5py.string_dtype())
        ds.attrs["str_dtype"] = value.dtype.str
    else:
        ds = parent.create_dataset(name, data=value)
    ds.attrs["type"] = "ndarray"


def _write_sequence(parent: h5py.Group, name: str, value: list | tuple) -> None:
    kind = "tuple" if isinstance(value, tuple) else "list"
    if _is_plain_number_list(value):
        parent.create_dataset(name, data=np.asarray(value)).attrs["type"] = kind
    elif _is_str_list(value):
        ds = parent.create_dataset(name, data=list(value), dtype=h5py.string_dtype())
        ds.attrs["type"] = kind
    else:
        g = parent.create_group(name)
        g.attrs["type"] = kind
        g.attrs["length"] = len(value)
        for k, item in enumerate(value):
            _write_value(g, str(k), item)


def _write_dict(parent: h5py.Group, name: str, value: dict) -> None:
    keys = list(value)
    bad_keys = TypeError(f"cannot store {name!r}: dict keys must be str, int, float or bool")
    try:
        keys_json = json.dumps(keys)
    except TypeError as exc:
        raise bad_keys from exc
    if json.loads(keys_json) != keys:
        raise bad_keys
    g = parent.create_group(name)
    g.attrs["type"] = "dict"
    g.attrs["keys"] = keys_json
    keyed = all(_plain_name(k) for k in keys)
    g.attrs["keyed"] = keyed
    for k, key in enumerate(keys):
        _write_value(g, key if keyed else str(k), value[key])


def _plain_name(key: Any) -> bool:
    """A dict key usable as an HDF5 member name as it is."""
    return type(key) is str and key not in ("", ".") and "/" not in key


def _write_dataclass(parent: h5py.Group, name: str, value: Any) -> None:
    g = parent.create_group(name)
    g.attrs["type"] = "dataclass"
    g.attrs["class"] = class_path(value)
    for f in dataclasses.fields(value):
        _write_value(g, f.name, getattr(value, f.name))


# ---------------------------------------------------------------------------------------------
# decoding


def resolve_class(path: str) -> type:
    """The dataclass named by ``module:QualName``. Only flexwing's own modules are imported on
    demand; a class from elsewhere must be in a module that is already imported, so reading a
    file never runs code the user did not load."""
    module_name, _, qualname = path.partition(":")
    module = sys.modules.get(module_name)
    if module is None and module_name.split(".")[0] != "flexwing":
        raise ResultFileError(
            f"result class {path!r} cannot be found (import {module_name!r} before loading)"
        )
    try:
        module = module or importlib.import_module(module_name)
        obj: Any = module
        for part in qualname.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError) as exc:
        raise ResultFileError(f"result class {path!r} cannot be found ({exc})") from exc
    if not (isinstance(obj, type) and dataclasses.is_dataclass(obj)):
        raise ResultFileError(f"{path!r} is not a dataclass")
    return obj


def _attr_str(node: h5py.HLObject, key: str) -> str:
    v = node.attrs[key]
    return v.decode() if isinstance(v, bytes) else str(v)


def _read_value(node: h5py.Group | h5py.Dataset) -> Any:
    """Inverse of :func:`_write_value`."""
    kind = _attr_str(node, "type")
    if kind == "dataclass":
        return _read_dataclass(node)
    if kind == "none":
        return None
    if kind == "dict":
        keys = json.loads(_attr_str(node, "keys"))
        keyed = bool(node.attrs.get("keyed", False))
        return {key: _read_value(node[key if keyed else str(k)]) for k, key in enumerate(keys)}
    if kind in ("list", "tuple"):
        items = _read_sequence(node)
        return tuple(items) if kind == "tuple" else items
    if kind == "ndarray":
        return _read_array(node)
    if kind == "npscalar":
        return node[()]
    if kind == "str":
        return node.asstr()[()]
    if kind in _SCALARS:
        return _SCALARS[kind](node[()])
    raise ResultFileError(f"unknown stored type {kind!r} at {node.name}")


def _read_array(ds: h5py.Dataset) -> np.ndarray:
    if "str_dtype" in ds.attrs:
        return np.asarray(ds.asstr()[()], dtype=_attr_str(ds, "str_dtype"))
    return np.asarray(ds[()])


def _read_sequence(node: h5py.Group | h5py.Dataset) -> list:
    if isinstance(node, h5py.Group):
        return [_read_value(node[str(k)]) for k in range(int(node.attrs["length"]))]
    if h5py.check_string_dtype(node.dtype) is not None:
        return list(node.asstr()[()])
    return node[()].tolist()


def _read_dataclass(group: h5py.Group) -> Any:
    cls = resolve_class(_attr_str(group, "class"))
    values = {
        f.name: _read_value(group[f.name]) for f in dataclasses.fields(cls) if f.name in group
    }
    init = {f.name for f in dataclasses.fields(cls) if f.init}
    obj = cls(**{k: v for k, v in values.items() if k in init})
    for k, v in values.items():
        if k not in init:
            object.__setattr__(obj, k, v)
    return obj


# ---------------------------------------------------------------------------------------------
# files


def _write_contents(f: h5py.File, result: Any, aircraft: Any, parameters: dict | None) -> None:
    f.attrs["format"] = FORMAT
    f.attrs["format_version"] = FORMAT_VERSION
    f.attrs["flexwing_version"] = flexwing.__version__
    f.attrs["result_class"] = class_path(result)
    f.attrs["reader"] = READER
    f.attrs["created_utc"] = datetime.now(UTC).isoformat(timespec="seconds")
    _write_value(f, "result", result)
    if aircraft is not None:
        _write_value(f, "aircraft", aircraft)
    _write_value(f, "parameters", dict(parameters or {}))
    f.attrs["complete"] = True


def save_result(
    path: str | os.PathLike, result: Any, aircraft: Any = None, parameters: dict | None = None
) -> Path:
    """Write ``result`` (a dataclass instance), the ``aircraft`` it was computed for and the
    ``parameters`` of the run to the HDF5 file ``path``, atomically. Returns the path."""
    if not dataclasses.is_dataclass(result) or isinstance(result, type):
        raise TypeError(f"result must be a dataclass instance, got {type(result).__name__}")
    target = Path(path)
    with atomic_path(target) as tmp, h5py.File(tmp, "w") as f:  # fsync'ed, plain permissions
        _write_contents(f, result, aircraft, parameters)
    return target


def _h5_file(path: str | os.PathLike) -> h5py.File:
    """The HDF5 file opened for reading, or ResultFileError saying it is not one."""
    note_read(path)
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise ResultFileError(f"{os.fspath(path)}: not a readable HDF5 file ({exc})") from exc


def _open(path: str | os.PathLike) -> h5py.File:
    """A complete result file of a readable format version, open for reading."""
    f = _h5_file(path)
    if f.attrs.get("format") != FORMAT or not f.attrs.get("complete", False):
        f.close()
        raise ResultFileError(f"{os.fspath(path)}: not a complete flexwing result file")
    if int(f.attrs.get("format_version", 0)) not in READABLE_VERSIONS:
        version = f.attrs.get("format_version")
        f.close()
        raise ResultFileError(
            f"{os.fspath(path)}: format_version {version}; this flexwing reads "
            f"{', '.join(map(str, READABLE_VERSIONS))}"
        )
    return f


def read_metadata(path: str | os.PathLike) -> dict[str, Any]:
    """Format version, flexwing version, result class and creation time of a result file."""
    with _open(path) as f:
        return {
            "format_version": int(f.attrs["format_version"]),
            "flexwing_version": _attr_str(f, "flexwing_version"),
            "result_class": _attr_str(f, "result_class"),
            "created_utc": _attr_str(f, "created_utc"),
            "has_aircraft": "aircraft" in f,
        }


def load_result(path: str | os.PathLike) -> Any:
    """Any file flexwing writes, read back: a result file (``modes.h5``, ``static.h5``) as an
    instance of the class it was saved from; a simulation's ``history.h5`` (and its
    checkpoint) as the dict of ``flexwing.io.history``; ``.json`` (flutter.json, points) as a
    dict; ``statespace.npz``/``.mat`` as a dict of arrays (A, B, C, D, dt, names); a sweep's
    ``sweep.nc`` as an xarray Dataset; ``summary.csv`` as a list of row dicts. ParaView files
    (``.vtu``, ``.pvd``) are for ParaView."""
    p = Path(path)
    reader = _READERS_BY_SUFFIX.get(p.suffix.lower())
    if reader is not None:
        return reader(p)
    if p.suffix.lower() in (".vtu", ".vtp", ".pvd"):
        raise ResultFileError(f"{p}: a ParaView file; open it in ParaView (or meshio)")
    kind = _h5_format(p)
    if kind in _H5_READERS:
        return _H5_READERS[kind](p)
    with _open(p) as f:
        return _read_value(f["result"])


def _h5_format(path: Path) -> str | None:
    with _h5_file(path) as f:
        v = f.attrs.get("format")
    return v.decode() if isinstance(v, bytes) else (None if v is None else str(v))


def _read_json(path: Path) -> Any:
    note_read(path)
    return json.loads(path.read_text())


def _read_npz(path: Path) -> dict:
    note_read(path)
    with np.load(path) as d:
        return {k: d[k] for k in d.files}


def _read_mat(path: Path) -> dict:
    import scipy.io

    note_read(path)
    return {k: v for k, v in scipy.io.loadmat(path).items() if not k.startswith("__")}


def read_netcdf(path: Path) -> Any:
    """A NetCDF-4 file (h5netcdf engine) as an xarray Dataset, loaded into memory."""
    import xarray as xr

    note_read(path)
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        return ds.load()


def _read_csv(path: Path) -> list[dict]:
    import csv

    note_read(path)
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


_READERS_BY_SUFFIX = {
    ".json": _read_json,
    ".npz": _read_npz,
    ".mat": _read_mat,
    ".nc": read_netcdf,
    ".csv": _read_csv,
}
_H5_READERS = {
    history.FORMAT: history.read_history,
    history.CHECKPOINT_FORMAT: history.read_checkpoint,
}


def load_aircraft(path: str | os.PathLike) -> Any:
    """The Aircraft stored with the result in ``path`` (None if none was saved)."""
    with _open(path) as f:
        return _read_value(f["aircraft"]) if "aircraft" in f else None


def load_parameters(path: str | os.PathLike) -> dict:
    """The parameters of the run stored in ``path``."""
    with _open(path) as f:
        return _read_value(f["parameters"])
