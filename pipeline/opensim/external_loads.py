"""OpenSim ExternalLoads files: which ground reaction acts on which body, from which columns.

An ``ExternalForce`` names the body it acts on (``applied_to_body``), the frames its force and
point are expressed in, and three column-name prefixes into the GRF storage file: the force
``<force_identifier>x|y|z`` (N), the point of application ``<point_identifier>x|y|z`` (m) and
the free torque ``<torque_identifier>x|y|z`` (N·m). The storage file is the ExternalLoads'
``<datafile>``, relative to the xml file's folder as OpenSim resolves it (Windows backslashes
read as separators). Both dialects are read: OpenSim 3 (``Version
20302``, ``isDisabled``, ``data_source_name``, spaces around values) and OpenSim 4
(``appliesForce``).

A missing point identifier means the force acts at the origin of ``applied_to_body`` (point
zero, expressed in that body); a missing torque identifier means no free torque (zeros).
GRF files hold no angles: no column is converted, even when the file says ``inDegrees=yes``
(as subject01's does).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from pipeline.errors import UnloaderError
from pipeline.opensim.setup_files import XmlNode, opensim_element, read_xml, resolve_path
from pipeline.opensim.storage import read_storage
from pipeline.trial import ExternalLoad, Table

AXES = ("x", "y", "z")


def external_loads_datafile(xml_path: str | os.PathLike) -> Path | None:
    """The GRF storage file an ExternalLoads xml names, resolved relative to the xml (None if unnamed).

    Example
    -------
    >>> from pipeline.paths import shipped_file
    >>> external_loads_datafile(shipped_file("datasets", "subject01/subject01_walk1_grf.xml")).name
    'subject01_walk1_grf.mot'
    """
    xml_path = Path(xml_path)
    loads = opensim_element(read_xml(xml_path), "ExternalLoads", xml_path)
    return _datafile(loads, xml_path)


def loads_element(xml_path: str | os.PathLike) -> XmlNode:
    """The ``ExternalLoads`` element of an ExternalLoads xml, for :func:`read_grf` and
    :func:`read_external_loads` to share (the file parsed once)."""
    xml_path = Path(xml_path)
    return opensim_element(read_xml(xml_path), "ExternalLoads", xml_path)


def read_external_loads(xml_path: str | os.PathLike, data: Table | str | os.PathLike | None = None, *,
                        element: XmlNode | None = None) -> list[ExternalLoad]:
    """The enabled ExternalForces of an ExternalLoads xml, resolved against their GRF table.

    ``data``: the GRF :class:`~pipeline.trial.Table` (or its path); None reads the xml's
    ``<datafile>`` (relative to the xml). Disabled forces (``isDisabled`` true or
    ``appliesForce`` false) are skipped. A column an identifier needs but the GRF file lacks
    is an UnloaderError naming the xml (and line) and the GRF file. ``element``: the file's
    :func:`loads_element`, when already parsed.

    Example
    -------
    >>> from pipeline.paths import shipped_file
    >>> loads = read_external_loads(shipped_file("datasets", "subject01/subject01_walk1_grf.xml"))
    >>> [(load.name, load.body) for load in loads]
    [('right', 'calcn_r'), ('left', 'calcn_l')]
    >>> round(float(loads[0].force[0, 1]), 1)  # N, vertical (OpenSim Y up)
    745.5
    """
    xml_path = Path(xml_path)
    loads = element if element is not None else loads_element(xml_path)
    table = _grf_table(loads, xml_path, data)
    objects = loads.child("objects")
    forces = [] if objects is None else objects.children_named("ExternalForce")
    return [_resolve(force, table, xml_path) for force in forces if _enabled(force, xml_path)]


def _datafile(loads: XmlNode, xml_path: Path) -> Path | None:
    text = loads.value("datafile") or ""
    if not text or text == "Unassigned":
        return None
    return resolve_path(text, xml_path.parent)


def _grf_table(loads: XmlNode, xml_path: Path, data: Table | str | os.PathLike | None) -> Table:
    if isinstance(data, Table):
        return data
    if data is not None:
        return read_storage(data, rotational=())
    return _read_datafile(loads, xml_path, min_rows=1)


def read_grf(xml_path: str | os.PathLike, *, min_rows: int = 1, element: XmlNode | None = None) -> Table:
    """The GRF storage file named by an ExternalLoads xml's ``<datafile>``, read with no angle conversion.

    Example
    -------
    >>> from pipeline.paths import shipped_file
    >>> read_grf(shipped_file("datasets", "subject01/subject01_walk1_grf.xml")).data.shape
    (1501, 18)
    """
    xml_path = Path(xml_path)
    loads = element if element is not None else loads_element(xml_path)
    return _read_datafile(loads, xml_path, min_rows=min_rows)


def _read_datafile(loads: XmlNode, xml_path: Path, *, min_rows: int) -> Table:
    datafile = _datafile(loads, xml_path)
    if datafile is None:
        raise UnloaderError("no <datafile> names the GRF storage file", file=xml_path, line=loads.line_of("datafile"))
    if not datafile.exists():  # a FIFO or device there is refused as such by read_storage, before it is opened
        beside = xml_path.parent / datafile.name
        hint = f"; a file of that name is beside the xml: write <datafile>{datafile.name}</datafile>" if beside.is_file() else ""
        raise UnloaderError(
            f"<datafile> {datafile.name!r} not found (looked for {datafile}, relative to the xml's folder{hint})",
            file=xml_path,
            line=loads.line_of("datafile"),
        )
    # GRF files hold no angles, whatever inDegrees says
    return read_storage(datafile, rotational=(), min_rows=min_rows)


def _truth(text: str | None, node: XmlNode, tag: str, xml_path: Path) -> bool | None:
    if text is None or text == "":
        return None
    if text.lower() in ("true", "1"):
        return True
    if text.lower() in ("false", "0"):
        return False
    raise UnloaderError(f"<{tag}> must be true or false, not {text!r}", file=xml_path, line=node.line_of(tag))


def _enabled(force: XmlNode, xml_path: Path) -> bool:
    disabled = _truth(force.value("isDisabled"), force, "isDisabled", xml_path)
    applies = _truth(force.value("appliesForce"), force, "appliesForce", xml_path)
    return not (disabled is True or applies is False)


def _resolve(force: XmlNode, table: Table, xml_path: Path) -> ExternalLoad:
    name = force.attrs.get("name", "")
    label = f"ExternalForce {name!r}" if name else "ExternalForce"
    body = force.value("applied_to_body") or ""
    if not body:
        raise UnloaderError(f"{label} has no <applied_to_body>", file=xml_path, line=force.line_of("applied_to_body"))
    n = len(table.time)
    vectors: dict[str, np.ndarray | None] = {}
    for tag in ("force_identifier", "point_identifier", "torque_identifier"):
        vectors[tag] = _vector(force, tag, table, xml_path, label)
    if vectors["force_identifier"] is None:
        raise UnloaderError(f"{label} has no <force_identifier>", file=xml_path, line=force.line_of("force_identifier"))
    point = vectors["point_identifier"]
    point_frame = force.value("point_expressed_in_body") or "ground"
    if point is None:  # OpenSim applies the force at the body's origin
        point, point_frame = np.zeros((n, 3)), body
    torque = vectors["torque_identifier"]
    return ExternalLoad(
        name=name or body,
        body=body,
        time=table.time,
        force=vectors["force_identifier"],
        point=point,
        torque=np.zeros((n, 3)) if torque is None else torque,
        force_expressed_in=force.value("force_expressed_in_body") or "ground",
        point_expressed_in=point_frame,
    )


def _vector(force: XmlNode, tag: str, table: Table, xml_path: Path, label: str) -> np.ndarray | None:
    prefix = force.value(tag) or ""
    if not prefix or prefix == "Unassigned":
        return None
    columns = [prefix + axis for axis in AXES]
    missing = [c for c in columns if c not in table.columns]
    if missing:
        grf = table.path if table.path is not None else "the GRF table"
        raise UnloaderError(
            f"{label}: <{tag}> {prefix!r} needs column(s) {', '.join(missing)}, which {grf} does not have",
            file=xml_path,
            line=force.line_of(tag),
        )
    index = [table.columns.index(c) for c in columns]
    if index == list(range(index[0], index[0] + 3)):  # adjacent x, y, z columns (as written): a view, no copy
        return table.data[:, index[0]: index[0] + 3]
    return np.column_stack([table.data[:, j] for j in index])
