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

The file is built in memory (h5py on a BytesIO, through the same low-level calls h5py's
high-level API makes, :class:`_Writer`), then its bytes are written to a temporary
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


_DIGESTS: dict = {}  # per process: (path, device, inode, size, mtime, ctime) → SHA-256 of a settled file
_DIGESTS_SIZE = 512
SETTLED_S = 2.0  # a file last changed longer ago than this is remembered by its stat


def sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes, hex; a FIFO, device or oversized file is refused unopened.

    A batch hashes each trial's inputs (the model too, shared by many trials) for its input key and
    again for the results file's provenance: the digest of a file is remembered per process by its
    path, device, inode, size and modification and change times (nanoseconds), but only once the
    file is older than SETTLED_S, so that a rewrite within the file system's time resolution cannot
    go unnoticed (git's "racy" rule).
    """
    from pipeline.errors import check_input_file
    from pipeline.files import remembered_per_file_version

    check_input_file(path, "an input file")
    return remembered_per_file_version(path, _DIGESTS, _DIGESTS_SIZE, _digest_of, SETTLED_S)


def _digest_of(path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


_COMPRESS_FROM = 1 << 18  # elements (2 MB of float64): smaller arrays are stored as they are


def _compression(value: np.ndarray) -> dict:
    """Dataset options: large arrays byte-shuffled and deflated (level 1), others uncompressed.

    Float histories gain little from deflate (15-35 %, shuffle + level 1 the best measured) and
    deflating cost about as much as writing the rest of the file (~40 MB/s, 10-45 ms for a typical
    trial's few compressed arrays): a typical trial's arrays (a 1,350-frame × 33-coordinate
    history, the torque sweep's 32 × 2,500 angles) are stored plain, the file ~11 % larger (2.1
    instead of 1.9 MB for subject01); a long trial's histories (10,000 frames) are still deflated.
    Any HDF5 reader opens both (deflate and shuffle are built into the library).
    """
    if value.size < _COMPRESS_FROM or value.dtype.kind not in "fiub":
        return {}
    return {"compression": "gzip", "compression_opts": 1, "shuffle": True}


class _Writer:
    """The low-level h5py calls the high-level ``attrs[...] =``, ``create_group`` and
    ``create_dataset`` make, with their types, dataspaces and property lists made once.

    A results file holds ~200 datasets and ~500 attributes; h5py's high-level API rebuilds
    the HDF5 type, dataspace and property lists of every one (3/4 of the file's write time).
    The calls and their arguments are the same, so the file's bytes are the same
    (``tests/results/test_fast_writer.py`` compares them with h5py's own high-level writer).
    What is not one of the common cases below (a non-ASCII name, a string dataset, a
    compressed array, an unusual scalar type) goes through the high-level API as before.

    Datasets are handed on as their low-level ids (no high-level wrapper: only their attributes
    follow). Every node is new, so an attribute can only exist already when this writer wrote
    that name to it before: each node's written names are kept (``seen``, one set per node),
    and HDF5 is asked (and the old attribute deleted, as ``attrs[...] =`` does) only for those.
    """

    def __init__(self) -> None:
        from h5py import h5d, h5p, h5s, h5t

        self.h5a, self.h5d, self.h5g, self.h5s = h5py.h5a, h5d, h5py.h5g, h5s
        self.scalar = h5s.create_simple(())  # what h5py makes for a 0-d value
        self.lcpl = h5p.create(h5p.LINK_CREATE)  # as h5py's Group._e(name, lcpl=True) for an ASCII name
        self.lcpl.set_create_intermediate_group(True)
        self.lcpl.set_char_encoding(h5t.CSET_ASCII)
        self.gcpl = h5p.create(h5p.GROUP_CREATE)  # Group.create_group: no creation order, no times
        self.gcpl.set_obj_track_times(False)
        self.dcpl = h5p.create(h5p.DATASET_CREATE)  # make_new_dset without chunks or filters
        self.dcpl.set_obj_track_times(False)
        self.dcpl.set_attr_creation_order(0)
        self.types: dict[Any, tuple] = {}  # numpy dtype → (file type, memory type)
        self.string = self._types(np.array("", dtype=_STRING).dtype)
        self.spaces: dict[tuple, Any] = {}  # shape → its simple dataspace (H5Dcreate copies it)
        self.names: dict[str, bytes | None] = {}  # name → its ASCII bytes (None: not ASCII)

    def _types(self, dtype: np.dtype) -> tuple:
        key = (dtype, h5py.check_string_dtype(dtype) if dtype.kind == "O" else None)  # a vlen str dtype equals dtype(object)
        if key not in self.types:
            self.types[key] = (h5py.h5t.py_create(dtype, logical=True), h5py.h5t.py_create(dtype))
        return self.types[key]

    def _ascii(self, name: str) -> bytes | None:
        if name not in self.names:
            try:
                self.names[name] = name.encode("ascii")
            except UnicodeEncodeError:
                self.names[name] = None
        return self.names[name]

    def attribute(self, node, name: str, value: Any, seen: set) -> None:
        """``node.attrs[name] = value`` (a str, bool, int, float or numpy scalar); ``node`` a group or
        a dataset (high-level, or a dataset's low-level id); ``seen`` the names written to it so far."""
        key = self._ascii(name)
        kind = type(value)
        types = None
        if kind is str:
            data, types = np.array(value, dtype=_STRING), self.string
        elif kind is float or kind is int or kind is bool or isinstance(value, np.generic):
            data = np.asarray(value)
        else:
            key = None
        if key is None or data.dtype.kind not in "fiubO":
            (h5py.Dataset(node) if isinstance(node, h5py.h5d.DatasetID) else node).attrs[name] = value
            seen.add(name)
            return
        file_type, memory_type = types or self._types(data.dtype)
        target = node if isinstance(node, h5py.h5d.DatasetID) else node.id
        if name in seen and self.h5a.exists(target, key):
            self.h5a.delete(target, key)
        seen.add(name)
        attr = self.h5a.create(target, key, file_type, self.scalar)
        try:
            attr.write(data, mtype=memory_type)
        finally:
            attr.close()

    def group(self, parent: h5py.Group, name: str) -> h5py.Group:
        """``parent.create_group(name)``."""
        key = self._ascii(name)
        if key is None or "/" in name:
            return parent.create_group(name)
        return h5py.Group(self.h5g.create(parent.id, key, lcpl=self.lcpl, gcpl=self.gcpl))

    def dataset(self, parent: h5py.Group, name: str, value: np.ndarray, **options):
        """``parent.create_dataset(name, data=value, **options)``: the low-level id (or, through the
        high-level API, the dataset)."""
        key = self._ascii(name)
        if options or key is None or "/" in name or value.dtype.kind not in "fiub" or value.dtype.hasobject:
            return parent.create_dataset(name, data=value, **options)
        data = np.asarray(value, order="C")
        if data.ndim == 0:
            space = self.scalar
        else:
            space = self.spaces.get(data.shape)
            if space is None:
                space = self.spaces[data.shape] = self.h5s.create_simple(data.shape)
        dataset = self.h5d.create(parent.id, key, self._types(data.dtype)[0], space, dcpl=self.dcpl)
        dataset.write(self.h5s.ALL, self.h5s.ALL, data)
        return dataset


def _write_value(writer: _Writer, group: h5py.Group, name: str, value: Any, meta: typing.Mapping, seen: set) -> None:
    """``value`` as ``group``'s item ``name``; ``seen``: the attribute names written to ``group`` so far."""
    if value is None:
        writer.attribute(group, name, _NONE, seen)
    elif dataclasses.is_dataclass(value):
        _write_dataclass(writer, writer.group(group, name), value)
    elif isinstance(value, dict):
        sub, names = writer.group(group, name), set()
        writer.attribute(sub, "__kind__", "dict", names)
        for key, item in value.items():
            _write_value(writer, sub, str(key), item, {}, names)
    elif isinstance(value, np.ndarray):
        dataset, names = writer.dataset(group, name, value, **_compression(value)), set()
        if "unit" in meta:  # a declared quantity: "" is dimensionless, stored as "1"
            writer.attribute(dataset, "units", meta["unit"] or "1", names)
        if meta.get("frame"):
            writer.attribute(dataset, "frame", meta["frame"], names)
    elif isinstance(value, (list, tuple)) and value and all(dataclasses.is_dataclass(v) for v in value):
        sub = writer.group(group, name)
        writer.attribute(sub, "__kind__", "list", set())
        for index, item in enumerate(value):
            _write_dataclass(writer, writer.group(sub, str(index)), item)
    elif isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        dataset = group.create_dataset(name, data=np.array(value, dtype=object), dtype=_STRING)
        writer.attribute(dataset, "__kind__", type(value).__name__, set())
    elif isinstance(value, (list, tuple)):
        dataset = writer.dataset(group, name, np.asarray(value))
        writer.attribute(dataset, "__kind__", type(value).__name__, set())
    elif isinstance(value, Path):
        writer.attribute(group, name, str(value), seen)
    elif isinstance(value, (bool, int, float, str, np.generic)):
        writer.attribute(group, name, value, seen)
    else:
        raise TypeError(f"cannot store {name}={value!r} of type {type(value).__name__} in HDF5")


def _write_dataclass(writer: _Writer, group: h5py.Group, instance: Any) -> None:
    """The fields as datasets, attributes and subgroups; the fields' docs and the scalars' units
    as one JSON attribute each (``__docs__``, ``__units__``: {field: text}, see :func:`field_metadata`)."""
    import json

    seen: set = set()
    writer.attribute(group, "__class__", f"{type(instance).__module__}.{type(instance).__qualname__}", seen)
    docs, units = {}, {}
    for f in dataclasses.fields(instance):
        value = getattr(instance, f.name)
        _write_value(writer, group, f.name, value, f.metadata, seen)
        if f.metadata.get("doc") and isinstance(value, np.ndarray):
            docs[f.name] = f.metadata["doc"]
        if f.metadata.get("unit") and isinstance(value, (bool, int, float, str, np.generic)):
            units[f.name] = f.metadata["unit"]
    if docs:
        writer.attribute(group, "__docs__", json.dumps(docs, ensure_ascii=False), seen)
    if units:
        writer.attribute(group, "__units__", json.dumps(units, ensure_ascii=False), seen)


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

    buffer, writer = io.BytesIO(), _Writer()
    with h5py.File(buffer, "w") as h5:
        _write_provenance(writer, h5, trial=trial, config_toml=config_toml, inputs=inputs, extra=extra or {})
        for name, output in stages.items():
            _write_dataclass(writer, writer.group(h5, name), output)
    return buffer.getvalue()


def _write_provenance(writer: _Writer, h5: h5py.File, *, trial: str, config_toml: str, inputs: dict, extra: dict) -> None:
    group, seen = writer.group(h5, "provenance"), set()
    writer.attribute(group, "package_version", __version__, seen)
    writer.attribute(group, "created_utc", _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"), seen)
    writer.attribute(group, "trial", trial, seen)
    group.create_dataset("config_toml", data=config_toml, dtype=_STRING)
    files = writer.group(group, "inputs")
    for role, file in inputs.items():
        entry, names = writer.group(files, role), set()
        writer.attribute(entry, "path", str(Path(file).resolve()), names)
        writer.attribute(entry, "sha256", sha256(file), names)
    for key, value in extra.items():
        _write_value(writer, group, key, value, {}, seen)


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
