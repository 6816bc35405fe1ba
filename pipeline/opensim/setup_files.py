"""OpenSim XML documents: a line-aware reader and the InverseDynamicsTool setup file.

OpenSim 3 (``Version="20302"``) writes values with spaces around them (``<model_file> a.osim
</model_file>``), OpenSim 4 (``Version="40000"``) without; both are read the same way.
Paths in a setup file are relative to the setup file's directory, as OpenSim resolves them;
Windows separators (``data\\walk_grf.mot``) are read as ``/`` (:func:`resolve_path`).
"""

from __future__ import annotations

import dataclasses
import os
import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

from pipeline.errors import UnloaderError, read_input_bytes


@dataclass
class XmlNode:
    """One XML element with the line it starts on (for error messages)."""

    tag: str
    attrs: dict[str, str]
    line: int
    text: str = ""
    children: list["XmlNode"] = field(default_factory=list)

    def child(self, tag: str) -> "XmlNode | None":
        """The first child element named ``tag``."""
        return next((c for c in self.children if c.tag == tag), None)

    def children_named(self, tag: str) -> list["XmlNode"]:
        return [c for c in self.children if c.tag == tag]

    def value(self, tag: str, default: str | None = None) -> str | None:
        """The stripped text of child ``tag`` (``default`` when absent)."""
        node = self.child(tag)
        return default if node is None else node.text.strip()

    def line_of(self, tag: str) -> int:
        """The line of child ``tag``, or this element's line when absent."""
        node = self.child(tag)
        return self.line if node is None else node.line


def _looks_like_storage(data: bytes) -> bool:
    """Whether bytes that are not XML start like an OpenSim storage file (a header ending in ``endheader``)."""
    head = data[:4096].lower()
    return b"endheader" in head and not head.lstrip().startswith(b"<")


def read_xml(path: str | os.PathLike) -> XmlNode:
    """Parse an XML file into :class:`XmlNode` elements that remember their line numbers.

    Raises UnloaderError for a missing file or malformed XML (with line and column).

    Example
    -------
    >>> from pipeline.paths import shipped_file
    >>> root = read_xml(shipped_file("datasets", "subject01/subject01_walk1_grf.xml"))
    >>> root.tag, root.attrs["Version"], root.children[0].tag
    ('OpenSimDocument', '20302', 'ExternalLoads')
    """
    path = Path(path)
    data = read_input_bytes(path, "an XML file")
    parser = xml.parsers.expat.ParserCreate()
    stack: list[XmlNode] = []
    roots: list[XmlNode] = []
    texts: list[list[str]] = []

    def start(tag: str, attrs: dict[str, str]) -> None:
        node = XmlNode(tag, dict(attrs), parser.CurrentLineNumber)
        (stack[-1].children if stack else roots).append(node)
        stack.append(node)
        texts.append([])

    def end(tag: str) -> None:
        stack.pop().text = "".join(texts.pop())

    def characters(text: str) -> None:
        if texts:
            texts[-1].append(text)

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.CharacterDataHandler = characters
    try:
        parser.Parse(data, True)
    except xml.parsers.expat.ExpatError as exc:
        message = xml.parsers.expat.ErrorString(exc.code)
        if _looks_like_storage(data):
            raise UnloaderError("an OpenSim storage file (.mot/.sto data), not XML: give the ExternalLoads .xml "
                                "that names it as its datafile", file=path) from None
        raise UnloaderError(f"not well-formed XML: {message}", file=path, line=exc.lineno, column=exc.offset + 1) from None
    except (ValueError, LookupError) as exc:  # e.g. an unknown encoding in the XML declaration
        raise UnloaderError(f"cannot read the XML: {exc}", file=path, line=parser.CurrentLineNumber) from None
    if not roots:
        raise UnloaderError("no XML element", file=path, line=1)
    return roots[0]


def opensim_element(root: XmlNode, tag: str, path: Path) -> XmlNode:
    """The ``tag`` element of an OpenSim document (the root itself or a child of ``OpenSimDocument``)."""
    if root.tag == tag:
        return root
    node = root.child(tag)
    if node is None:
        found = [c.tag for c in root.children] or [root.tag]
        raise UnloaderError(f"not an OpenSim {tag} file (found <{found[0]}>)", file=path, line=root.line)
    return node


def resolve_path(text: str, relative_to: Path) -> Path:
    """A path written in an OpenSim XML file, resolved as OpenSim resolves it: relative to
    ``relative_to`` (the XML file's folder) unless absolute. Backslashes (files written on
    Windows, where OpenSim accepts them) are taken as separators.

    Example
    -------
    >>> resolve_path("..\\\\grf\\\\walk_grf.mot", Path("/data/trial1")).as_posix()
    '/data/grf/walk_grf.mot'
    """
    text = text.strip().replace("\\", "/")
    return Path(os.path.normpath(relative_to / text))


def parse_float(node: XmlNode, tag: str, path: Path, default: float | None = None) -> float | None:
    """Child ``tag`` as one float; ``default`` when absent or empty."""
    text = node.value(tag)
    if not text:
        return default
    try:
        return float(text)
    except ValueError:
        raise UnloaderError(f"<{tag}> must be a number, not {text!r}", file=path, line=node.line_of(tag)) from None


# --------------------------------------------------------------------------- inverse dynamics setup


@dataclass
class IdSetup:
    """An OpenSim InverseDynamicsTool setup file, with its paths resolved (not checked).

    Input files (``coordinates_file``, ``external_loads_file``) are resolved against
    ``input_directory`` when it is given (itself relative to the setup file), else against
    the setup file's directory; ``model_file`` and ``results_directory`` against the setup
    file's directory; ``output_gen_force_file`` inside ``results_directory``. The resolved
    paths may not exist (setup files often point outside a dataset): see
    :meth:`missing_inputs`.
    """

    setup_file: Path
    name: str
    model_file: Path | None
    coordinates_file: Path | None
    external_loads_file: Path | None
    time_range: tuple[float, float] | None  # s
    lowpass_cutoff_hz: float | None  # None: no filtering (OpenSim's negative value)
    forces_to_exclude: list[str]
    output_gen_force_file: Path | None
    results_directory: Path
    input_directory: Path | None = None

    def missing_inputs(self) -> list[str]:
        """Names of the input fields whose resolved file does not exist."""
        inputs = {
            "model_file": self.model_file,
            "coordinates_file": self.coordinates_file,
            "external_loads_file": self.external_loads_file,
        }
        return [name for name, p in inputs.items() if p is None or not p.is_file()]

    def with_inputs_beside_setup(self) -> "IdSetup":
        """A copy where each missing input is replaced by the file of the same name next to
        the setup file, when there is one (datasets often ship a setup file whose paths
        pointed into the authors' tree). Inputs still missing stay as they were.

        Example
        -------
        >>> from pipeline.paths import shipped_file
        >>> setup = read_id_setup(shipped_file("datasets", "lenhart2015/inverse_dynamics_settings.xml"))
        >>> setup.missing_inputs(), setup.with_inputs_beside_setup().missing_inputs()
        (['model_file', 'coordinates_file', 'external_loads_file'], [])
        """
        changes = {}
        for name in self.missing_inputs():
            current = getattr(self, name)
            if current is not None:
                beside = self.setup_file.resolve().parent / current.name
                if beside.is_file():
                    changes[name] = beside
        return dataclasses.replace(self, **changes)


def read_id_setup(path: str | os.PathLike) -> IdSetup:
    """Read an OpenSim InverseDynamicsTool setup file (OpenSim 3 or 4 dialect).

    Example
    -------
    >>> from pipeline.paths import shipped_file
    >>> setup = read_id_setup(shipped_file("datasets", "subject01/subject01_Setup_InverseDynamics.xml"))
    >>> setup.time_range, setup.lowpass_cutoff_hz, setup.coordinates_file.name
    ((0.4, 1.6), 6.0, 'subject01_walk1_ik.mot')
    """
    path = Path(path)
    tool = opensim_element(read_xml(path), "InverseDynamicsTool", path)
    base = path.resolve().parent
    input_text = tool.value("input_directory") or ""
    input_directory = resolve_path(input_text, base) if input_text else None
    inputs = input_directory or base

    def resolved(tag: str, relative_to: Path) -> Path | None:
        text = tool.value(tag) or ""
        if not text or text == "Unassigned":
            return None
        return resolve_path(text, relative_to)

    results_directory = resolve_path(tool.value("results_directory") or ".", base)
    cutoff = parse_float(tool, "lowpass_cutoff_frequency_for_coordinates", path, default=-1.0)
    return IdSetup(
        setup_file=path,
        name=tool.attrs.get("name", path.stem),
        model_file=resolved("model_file", base),
        coordinates_file=resolved("coordinates_file", inputs),
        external_loads_file=resolved("external_loads_file", inputs),
        time_range=_time_range(tool, path),
        lowpass_cutoff_hz=cutoff if cutoff is not None and cutoff > 0 else None,
        forces_to_exclude=(tool.value("forces_to_exclude") or "").split(),
        output_gen_force_file=resolved("output_gen_force_file", results_directory),
        results_directory=results_directory,
        input_directory=input_directory,
    )


def _time_range(tool: XmlNode, path: Path) -> tuple[float, float] | None:
    text = tool.value("time_range")
    if not text:
        return None
    line = tool.line_of("time_range")
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        raise UnloaderError(f"<time_range> must be two numbers (s), not {text!r}", file=path, line=line) from None
    if len(values) != 2:
        raise UnloaderError(f"<time_range> must be two numbers (s), not {text!r}", file=path, line=line)
    if not values[0] < values[1]:
        raise UnloaderError(f"<time_range> start {values[0]} s is not before its end {values[1]} s", file=path, line=line)
    return values[0], values[1]
