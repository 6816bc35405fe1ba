"""Describing OpenSim input files for ``unloader inspect``: what a file holds, as this pipeline reads it."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pipeline.gait_events import GaitEventConfig, detect_gait_events, foot_events, vertical_grf
from pipeline.opensim.external_loads import external_loads_datafile, read_external_loads
from pipeline.opensim.setup_files import opensim_element, read_id_setup, read_xml
from pipeline.opensim.storage import header_version, read_storage, units_note
from pipeline.trial import Table


def describe(path: str | os.PathLike) -> str:
    """A short human-readable description of an OpenSim input file (``unloader inspect``).

    Storage files: kind (kinematics / GRF / inverse dynamics / joint reaction / muscle forces,
    told by their columns), rows, columns, time range, rate, units and, for GRF files, the
    contact events of each vertical force column. XML files: ExternalLoads (forces, bodies,
    data file, gait events) or an InverseDynamicsTool setup (its resolved inputs).

    Example
    -------
    >>> from pipeline.paths import shipped_file
    >>> print(describe(shipped_file("datasets", "subject01/subject01_walk1_ik.mot")).splitlines()[1])
      kind: kinematics (generalized coordinates)
    """
    path = Path(path)
    if path.suffix.lower() in (".xml", ".osim"):
        return _describe_xml(path)
    table = read_storage(path)
    kind = storage_kind(table)
    if not kind.startswith("kinematics"):
        table = read_storage(path, rotational=())
    lines = [f"{path}", f"  kind: {kind}"]
    lines += _describe_table(table, kind)
    if kind.startswith("ground reaction"):
        lines += _describe_grf_events(table)
    return "\n".join(lines)


def storage_kind(table: Table) -> str:
    """What a storage file holds, told by its column names (and header name).

    Example
    -------
    >>> import numpy as np
    >>> storage_kind(Table(np.zeros(1), ["ground_force_vy"], np.zeros((1, 1)), False))
    'ground reaction forces (GRF)'
    """
    columns = [c.lower() for c in table.columns]
    raw = table.raw_columns or table.columns
    title = table.header.get("name", "").lower()
    if any("_on_" in c and "_in_" in c and c.endswith(("_fx", "_fy", "_fz")) for c in columns):
        return "joint reaction loads"
    if any("force" in c and c.endswith(("vx", "vy", "vz")) for c in columns):
        return "ground reaction forces (GRF)"
    generalized = sum(c.endswith(("_moment", "_force")) for c in columns)
    if columns and generalized >= len(columns) / 2:
        return "inverse dynamics generalized forces"
    if any(r.startswith("/forceset/") for r in raw) or "force" in title:
        return "muscle/actuator forces"
    return "kinematics (generalized coordinates)"


def _describe_table(table: Table, kind: str) -> list[str]:
    n = len(table.time)
    lines = [f"  rows: {n}   columns: {len(table.columns)} (+ time)"]
    if n:
        lines.append(f"  time: {table.time[0]:g} to {table.time[-1]:g} s")
    if n >= 2:
        steps = np.diff(table.time)
        spread = float(np.ptp(steps) / np.mean(steps))
        note = f" (mean; time steps vary by {100 * spread:.2g} %)" if spread > 1e-3 else ""
        lines.append(f"  rate: {table.rate_hz:.6g} Hz{note}")
    declared = units_note(table)
    if kind.startswith("kinematics"):
        angles = sum(table.rotational)
        unit = "deg" if table.in_degrees else "rad"
        lines.append(
            f"  units: {declared}; {angles} rotational coordinate(s) in {unit} in the file (rad in memory), "
            f"{len(table.columns) - angles} translational/other in m"
        )
    else:
        lines.append(f"  units: {declared}; no angle columns: values as written, SI (N, N·m, m)")
    declared_columns = table.header.get("nColumns")
    if declared_columns is not None and int(declared_columns) != len(table.columns) + 1:
        lines.append(
            f"  header: nColumns={declared_columns} ignored (version {header_version(table.header)}: OpenSim reads "
            f"the column line, {len(table.columns) + 1} columns)"
        )
    shown = ", ".join(table.columns[:8]) + (", ..." if len(table.columns) > 8 else "")
    lines.append(f"  columns: {shown}")
    return lines


def _describe_grf_events(table: Table) -> list[str]:
    gait = GaitEventConfig()
    lines = [f"  contact events (vertical force > {gait.threshold_n:g} N):"]
    for column in table.columns:
        if "force" in column.lower() and column.lower().endswith("vy"):
            strikes, offs = foot_events(table.time, table.column(column), gait)
            lines.append(f"    {column}: heel strikes {_times(strikes)}; toe offs {_times(offs)}")
    return lines


def _times(values: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.3f}" for v in values) + "] s" if len(values) else "none"


def _describe_xml(path: Path) -> str:
    root = read_xml(path)
    tags = {root.tag} | {c.tag for c in root.children}
    if "ExternalLoads" in tags:
        return _describe_external_loads(path)
    if "InverseDynamicsTool" in tags:
        return _describe_id_setup(path)
    if "Model" in tags:
        model = opensim_element(root, "Model", path)
        return f"{path}\n  kind: OpenSim model {model.attrs.get('name', '')!r} (Version {root.attrs.get('Version', '?')})"
    inner = root.children[0].tag if root.children else root.tag
    return f"{path}\n  kind: XML <{inner}> (not an OpenSim file this pipeline reads)"


def _describe_external_loads(path: Path) -> str:
    root = read_xml(path)
    datafile = external_loads_datafile(path)
    lines = [f"{path}", "  kind: external loads xml (OpenSim ExternalLoads)", f"  version: {root.attrs.get('Version', '?')}"]
    lines.append(f"  datafile: {datafile if datafile is not None else 'none'}")
    loads = read_external_loads(path)
    for load in loads:
        lines.append(
            f"  {load.name}: on {load.body}, force in {load.force_expressed_in}, point in {load.point_expressed_in}"
        )
    for side in ("r", "l"):
        if vertical_grf(loads, side) is None:
            continue
        events = detect_gait_events(loads, GaitEventConfig(side=side), xml_path=path)
        lines.append(
            f"  side {side}: heel strikes {_times(events.heel_strikes)}; toe offs {_times(events.toe_offs)}; "
            f"cycle {events.cycle_start:.3f}-{events.cycle_end:.3f} s ({events.cycle_source})"
        )
    return "\n".join(lines)


def _describe_id_setup(path: Path) -> str:
    setup = read_id_setup(path)
    lines = [f"{path}", "  kind: setup xml (OpenSim InverseDynamicsTool)", f"  name: {setup.name}"]
    missing = set(setup.missing_inputs())
    beside = setup.with_inputs_beside_setup()
    for field_name in ("model_file", "coordinates_file", "external_loads_file"):
        value = getattr(setup, field_name)
        note = ""
        if field_name in missing:
            found = getattr(beside, field_name)
            note = "  (missing" + (f"; the same name is beside the setup file: {found.name})" if found != value else ")")
        lines.append(f"  {field_name}: {value}{note}")
    if setup.time_range is not None:
        lines.append(f"  time_range: {setup.time_range[0]:g} to {setup.time_range[1]:g} s")
    cutoff = "none" if setup.lowpass_cutoff_hz is None else f"{setup.lowpass_cutoff_hz:g} Hz"
    lines.append(f"  lowpass cutoff (coordinates): {cutoff}")
    lines.append(f"  forces_to_exclude: {', '.join(setup.forces_to_exclude) or 'none'}")
    lines.append(f"  output: {setup.output_gen_force_file}")
    return "\n".join(lines)
