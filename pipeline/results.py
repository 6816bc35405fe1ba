"""One HDF5 file per trial: every stage's output, with units, and the provenance of the run.

Layout (one group per stage, written by :func:`write_results`)::

    /provenance          attrs: package_version, created_utc, trial, start_time_s, end_time_s
        config_toml      the resolved configuration (TOML text)
        inputs/<role>    attrs: path, sha256
    /<stage>             one group per stage output dataclass (ingest, dynamics, contact, ...)
        <field>          numpy arrays as datasets, attrs ``units`` (and ``frame``)
        attrs            scalars and strings of the dataclass
        <field>/         nested dataclasses and dicts as subgroups

A stage output is a dataclass; arrays become datasets, scalars and strings attributes,
lists of strings string datasets, nested dataclasses and dicts subgroups.
:func:`read_stage` rebuilds the same dataclass from its group.

The file is built in memory (h5py on a BytesIO), then its bytes are written to a temporary
name in the same directory and renamed into place only when complete: an interrupted run
never leaves a truncated file and never destroys an earlier good one, and a full disk is an
ordinary ``OSError`` from ``write`` (HDF5 itself never meets it; it is not fail-safe there).
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import importlib
import typing
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from pipeline import __version__
from pipeline.files import atomic_write_bytes

_STRING = h5py.string_dtype("utf-8")
_NONE = "__none__"


def sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes, hex; a FIFO, device or oversized file is refused unopened."""
    from pipeline.errors import check_input_file

    check_input_file(path, "an input file")
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


_COMPRESS_FROM = 16384  # elements: smaller arrays are stored as they are


def _compression(value: np.ndarray) -> dict:
    """Dataset options: large arrays byte-shuffled and deflated (level 1), others uncompressed.

    Float histories gain little from deflate (~15 %) and it cost half of a file's write time;
    shuffle + level 1 compresses them better than level 4 alone did, at a fraction of the time.
    Any HDF5 reader opens both (deflate and shuffle are built into the library).
    """
    if value.size < _COMPRESS_FROM or value.dtype.kind not in "fiub":
        return {}
    return {"compression": "gzip", "compression_opts": 1, "shuffle": True}


def _write_value(group: h5py.Group, name: str, value: Any, meta: typing.Mapping) -> None:
    if value is None:
        group.attrs[name] = _NONE
    elif dataclasses.is_dataclass(value):
        _write_dataclass(group.create_group(name), value)
    elif isinstance(value, dict):
        sub = group.create_group(name)
        sub.attrs["__kind__"] = "dict"
        for key, item in value.items():
            _write_value(sub, str(key), item, {})
    elif isinstance(value, np.ndarray):
        dataset = group.create_dataset(name, data=value, **_compression(value))
        if "unit" in meta:  # a declared quantity: "" is dimensionless, stored as "1"
            dataset.attrs["units"] = meta["unit"] or "1"
        if meta.get("frame"):
            dataset.attrs["frame"] = meta["frame"]
    elif isinstance(value, (list, tuple)) and value and all(dataclasses.is_dataclass(v) for v in value):
        sub = group.create_group(name)
        sub.attrs["__kind__"] = "list"
        for index, item in enumerate(value):
            _write_dataclass(sub.create_group(str(index)), item)
    elif isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        dataset = group.create_dataset(name, data=np.array(value, dtype=object), dtype=_STRING)
        dataset.attrs["__kind__"] = type(value).__name__
    elif isinstance(value, (list, tuple)):
        dataset = group.create_dataset(name, data=np.asarray(value))
        dataset.attrs["__kind__"] = type(value).__name__
    elif isinstance(value, Path):
        group.attrs[name] = str(value)
    elif isinstance(value, (bool, int, float, str, np.generic)):
        group.attrs[name] = value
    else:
        raise TypeError(f"cannot store {name}={value!r} of type {type(value).__name__} in HDF5")


def _write_dataclass(group: h5py.Group, instance: Any) -> None:
    """The fields as datasets, attributes and subgroups; the fields' docs and the scalars' units
    as one JSON attribute each (``__docs__``, ``__units__``: {field: text}, see :func:`field_metadata`)."""
    import json

    group.attrs["__class__"] = f"{type(instance).__module__}.{type(instance).__qualname__}"
    docs, units = {}, {}
    for f in dataclasses.fields(instance):
        value = getattr(instance, f.name)
        _write_value(group, f.name, value, f.metadata)
        if f.metadata.get("doc") and isinstance(value, np.ndarray):
            docs[f.name] = f.metadata["doc"]
        if f.metadata.get("unit") and isinstance(value, (bool, int, float, str, np.generic)):
            units[f.name] = f.metadata["unit"]
    if docs:
        group.attrs["__docs__"] = json.dumps(docs, ensure_ascii=False)
    if units:
        group.attrs["__units__"] = json.dumps(units, ensure_ascii=False)


def field_metadata(group: h5py.Group, name: str) -> dict[str, str]:
    """``units``, ``frame`` and ``doc`` of field ``name`` of a stage group ({} for what is not stored).

    Datasets carry ``units`` (and ``frame``) attributes; the docs of a group's datasets and the
    units of its scalar attributes are one JSON attribute each on the group (``__docs__``,
    ``__units__``); files written before that carry per-item ``doc`` and ``<name>.units`` attributes.
    """
    import json

    out = {}
    if name in group and isinstance(group[name], h5py.Dataset):
        out.update({k: str(group[name].attrs[k]) for k in ("units", "frame", "doc") if k in group[name].attrs})
    for key, attr in (("doc", "__docs__"), ("units", "__units__")):
        if attr in group.attrs:
            text = json.loads(group.attrs[attr]).get(name)
            if text:
                out.setdefault(key, text)
    if f"{name}.units" in group.attrs:
        out.setdefault("units", str(group.attrs[f"{name}.units"]))
    return out


def _read_value(group: h5py.Group, name: str, hint: Any) -> Any:
    if name in group.attrs:
        value = group.attrs[name]
        if isinstance(value, str) and value == _NONE:
            return None
        if isinstance(value, np.generic):
            value = value.item()
        if hint is Path or hint == (Path | None):
            return Path(value)
        return value
    node = group[name]
    if isinstance(node, h5py.Group):
        if node.attrs.get("__kind__") == "list":
            item_hint = next(iter(typing.get_args(hint)), Any)
            return [_read_dataclass(node[str(i)], _class_of(node[str(i)], item_hint)) for i in range(len(node))]
        if node.attrs.get("__kind__") == "dict":
            return {key: _read_value(node, key, Any) for key in list(node.attrs) + list(node) if key != "__kind__"}
        return _read_dataclass(node, _class_of(node, hint))
    kind = node.attrs.get("__kind__")
    if node.dtype.kind == "O" or h5py.check_string_dtype(node.dtype):
        items = [v.decode() if isinstance(v, bytes) else v for v in node[()]]
        return tuple(items) if kind == "tuple" else items
    data = node[()]
    if kind == "list":
        return data.tolist()
    if kind == "tuple":
        return tuple(data.tolist())
    return data


def _class_of(group: h5py.Group, hint: Any) -> type:
    """The dataclass a group was written from: its type hint, else its ``__class__`` attribute."""
    for candidate in (hint, *typing.get_args(hint)):
        if dataclasses.is_dataclass(candidate):
            return candidate
    qualified = str(group.attrs.get("__class__", ""))
    module_name, _, name = qualified.rpartition(".")
    if module_name.startswith("pipeline"):  # only the package's own classes are rebuilt
        cls = getattr(importlib.import_module(module_name), name, None)
        if dataclasses.is_dataclass(cls):
            return cls
    raise TypeError(f"cannot tell which dataclass {group.name} holds ({qualified or 'no __class__'})")


def _read_dataclass(group: h5py.Group, cls: type) -> Any:
    hints = typing.get_type_hints(cls)
    values = {}
    for f in dataclasses.fields(cls):
        if f.name in group.attrs or f.name in group:
            values[f.name] = _read_value(group, f.name, hints.get(f.name, Any))
    return cls(**values)


def write_results(
    path: str | Path,
    stages: dict[str, Any],
    *,
    trial: str,
    config_toml: str,
    inputs: dict[str, Path],
    extra: dict[str, Any] | None = None,
) -> Path:
    """Write one trial's stage outputs and provenance to ``path`` atomically.

    ``stages`` maps a stage name (``ingest``, ``dynamics``, ...) to its output dataclass;
    ``inputs`` maps a role (``kinematics``, ``external_loads``, ...) to the input file, whose
    SHA-256 is recorded; ``extra`` adds provenance attributes (filter settings, the F_axial
    source, ...).
    """
    path = Path(path)
    image = results_image(stages, trial=trial, config_toml=config_toml, inputs=inputs, extra=extra)
    return atomic_write_bytes(path, image)


def results_image(
    stages: dict[str, Any], *, trial: str, config_toml: str, inputs: dict[str, Path], extra: dict[str, Any] | None = None
) -> bytes:
    """The bytes of a results file (see :func:`write_results`), built in memory."""
    import io

    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as h5:
        _write_provenance(h5, trial=trial, config_toml=config_toml, inputs=inputs, extra=extra or {})
        for name, output in stages.items():
            _write_dataclass(h5.create_group(name), output)
    return buffer.getvalue()


def _write_provenance(h5: h5py.File, *, trial: str, config_toml: str, inputs: dict, extra: dict) -> None:
    group = h5.create_group("provenance")
    group.attrs["package_version"] = __version__
    group.attrs["created_utc"] = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    group.attrs["trial"] = trial
    group.create_dataset("config_toml", data=config_toml, dtype=_STRING)
    files = group.create_group("inputs")
    for role, file in inputs.items():
        entry = files.create_group(role)
        entry.attrs["path"] = str(Path(file).resolve())
        entry.attrs["sha256"] = sha256(file)
    for key, value in extra.items():
        _write_value(group, key, value, {})


def read_stage(path: str | Path, stage: str, cls: type) -> Any:
    """The output dataclass ``cls`` of ``stage`` as stored in the results file at ``path``.

    Example
    -------
    >>> # dyn = read_stage("results/subject01_walk1.h5", "dynamics", DynamicsResult)
    """
    with h5py.File(path, "r") as h5:
        return _read_dataclass(h5[stage], cls)


def read_provenance(path: str | Path) -> dict[str, Any]:
    """The provenance group as a plain dict (inputs as {role: {path, sha256}})."""
    with h5py.File(path, "r") as h5:
        group = h5["provenance"]
        info: dict[str, Any] = {key: _read_value(group, key, Any) for key in group.attrs}
        info["config_toml"] = group["config_toml"].asstr()[()]
        info["inputs"] = {role: dict(entry.attrs) for role, entry in group["inputs"].items()}
        for key in group:
            if key not in ("config_toml", "inputs"):
                info[key] = _read_value(group, key, Any)
        return info


def is_complete(path: str | Path, stages: typing.Iterable[str]) -> bool:
    """True when ``path`` is a readable results file holding every stage named."""
    try:
        with h5py.File(path, "r") as h5:
            return "provenance" in h5 and all(stage in h5 for stage in stages)
    except (OSError, KeyError):
        return False


def export_sto(stages: dict[str, Any], out_prefix: str | Path) -> list[Path]:
    """The main curves as OpenSim ``.sto`` files (``inDegrees=no``; SI, unit in each column name).

    ``<prefix>_knee_loads.sto`` (contact stage time): F_axial, M_add, MCF, LCF, δ_M, δ_L,
    the chosen correction's θ_s, θ_des, MCF', LCF', the muscles' share of M_add and the
    soft-tissue moment at lift-off; ``<prefix>_brace_control.sto`` (control
    time, several cycles): θ_des, θ, e, T_brace command and applied, v, d;
    ``<prefix>_unloading_per_torque.sto`` (first column the saturation T_max in N·m, not time):
    closed-loop medial unloading and lateral overload at the second MCF peak per level.
    """
    from pipeline.opensim.storage import write_columns

    out_prefix = Path(out_prefix)
    written = []
    contact, unloading = stages.get("contact"), stages.get("unloading")
    if contact is not None and unloading is not None:
        case = unloading.chosen or unloading.medial_minimum
        columns = {
            "F_axial_N": contact.F_axial, "M_add_Nm": contact.M_add, "MCF_N": contact.MCF, "LCF_N": contact.LCF,
            "delta_M_m": contact.delta_M, "delta_L_m": contact.delta_L, "theta_s_rad": case.theta_s,
            "theta_des_rad": case.theta_des, "MCF_corrected_N": case.MCF, "LCF_corrected_N": case.LCF,
            "M_muscle_Nm": contact.M_muscle if contact.M_muscle is not None else np.zeros_like(contact.time),
            "tissue_moment_Nm": contact.tissue_moment,
        }
        path = Path(f"{out_prefix}_knee_loads.sto")
        write_columns(path, contact.time, list(columns), np.column_stack(list(columns.values())), name="knee loads")
        written.append(path)
    control = stages.get("control")
    if control is not None:
        columns = {
            "theta_des_rad": control.theta_des, "theta_rad": control.theta, "error_rad": control.error,
            "T_brace_command_Nm": control.torque_command, "T_brace_Nm": control.torque,
            "robust_term_Nm": control.robust, "disturbance_Nm": control.disturbance,
        }
        path = Path(f"{out_prefix}_brace_control.sto")
        write_columns(path, control.time, list(columns), np.column_stack(list(columns.values())), name="brace control")
        written.append(path)
    curve = stages.get("brace_unloading")
    if curve is not None:  # unloading per N·m: the "time" column holds the saturation level T_max (N·m)
        columns = {
            "max_abs_error_rad": curve.max_abs_error_rad, "medial_unloading_bw": curve.medial_unloading_bw,
            "lateral_overloading_bw": curve.lateral_overloading_bw, "medial_unloading_N": curve.medial_unloading_n[:, 1],
            "lateral_overloading_N": curve.lateral_overloading_n[:, 1], "peak_MCF_N": curve.peak_mcf_n,
        }
        path = Path(f"{out_prefix}_unloading_per_torque.sto")
        write_columns(path, curve.t_max_nm, list(columns), np.column_stack(list(columns.values())),
                      name="unloading per torque (first column: T_max in N.m)")
        written.append(path)
    return written


def check_results_file(path: str | Path, stages: typing.Iterable[str]) -> Path:
    """UnloaderError unless ``path`` is a complete results file whose time columns are sane.

    Checked before a reader (``unloader view``, ``plot``) uses it: a regular file within the
    size limit, HDF5, with provenance and every stage named, and every ``time`` dataset a
    1-D array of finite, strictly increasing numbers (a damaged or hand-edited file would
    otherwise draw nothing, or fail deep inside a plot).
    """
    from pipeline.errors import UnloaderError, check_input_file

    check_input_file(path, "a results file")
    try:
        handle = h5py.File(path, "r")
    except OSError:
        raise UnloaderError("not an HDF5 results file (written by `unloader run`)", file=path) from None
    with handle as h5:
        missing = [name for name in ("provenance", *stages) if name not in h5]
        if missing:
            raise UnloaderError(f"not a complete results file: no {', '.join(missing)}", file=path)
        problems: list[str] = []

        def visit(name: str, node) -> None:
            if not problems and isinstance(node, h5py.Dataset) and name.rsplit("/", 1)[-1] == "time":
                problems.extend(_time_problem(name, node))

        h5.visititems(visit)
        if problems:
            raise UnloaderError(problems[0], file=path)
    return Path(path)


def _time_problem(name: str, dataset: h5py.Dataset) -> list[str]:
    if dataset.dtype.kind not in "fiu" or dataset.ndim != 1:
        return [f"{name} is not a column of numbers (dtype {dataset.dtype}, {dataset.ndim}-D)"]
    values = dataset[()]
    if not np.isfinite(values).all():
        return [f"{name} holds NaN or infinite times"]
    if values.size > 1 and not (np.diff(values) > 0).all():
        return [f"{name} is not strictly increasing"]
    return []
