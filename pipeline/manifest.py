"""Cohorts as lists of trials: batch manifests (TOML or CSV) and cohort directory trees.

A manifest row or a ``subject.toml`` becomes a :class:`pipeline.job.TrialSpec`; every field
is checked here (its type, a finite subject mass and height in human ranges, the braced
``side`` r or l, an OA fraction in 0–1), so a wrong cell is one error naming the manifest,
its line (CSV) and the field.
"""

from __future__ import annotations

import csv
import dataclasses
import logging
import math
import re
from pathlib import Path

from pipeline.config import read_toml
from pipeline.errors import MAX_TEXT_CONFIG_BYTES, UnloaderError, read_input_bytes
from pipeline.files import safe_component
from pipeline.gait_events import side_from_text
from pipeline.job import TrialSpec

log = logging.getLogger(__name__)

_SPEC_KEYS = {f.name for f in dataclasses.fields(TrialSpec)}
_ALIASES = {"loads": "external_loads", "ik": "kinematics", "jr": "joint_reaction", "so_forces": "muscle_forces",
            "id": "inverse_dynamics"}  # the CLI's and OpenSim's short names
# As labs name the fields: taken only when the field itself is not given (else the column is no field, and
# said so), and a side only when it reads as one (a lab's "knee" column may hold "OA" or "TKA").
_LAB_NAMES = {"knee": "side", "braced_knee": "side", "leg": "side", "body_mass": "mass", "mass_kg": "mass",
              "height_m": "height"}


def field_name(column) -> str:
    """A manifest column as a TrialSpec field: case, spaces and dashes as labs write them
    (``External Loads``, ``joint-reaction``), the CLI's short names (``loads``).

    >>> field_name(" External-Loads "), field_name("Mass"), field_name("loads")
    ('external_loads', 'mass', 'external_loads')
    """
    name = str(column).strip().lower().replace("-", "_").replace(" ", "_")
    return _ALIASES.get(name, name)


def _normalised(row: dict) -> dict:
    """``row`` with its TrialSpec columns under their field names, a lab's name of a field (``knee``,
    ``body_mass``: :data:`_LAB_NAMES`) for one the row does not give; other columns as they are.

    >>> _normalised({"Side": "l", "knee": "OA", "mass_kg": 70})
    {'side': 'l', 'knee': 'OA', 'mass': 70}
    >>> _normalised({"knee": "left"}), _normalised({"knee": "TKA"})
    ({'side': 'left'}, {'knee': 'TKA'})
    """
    out = {(field_name(k) if field_name(k) in _SPEC_KEYS else k): v for k, v in row.items()}
    given = {k for k, v in out.items() if v not in ("", None)}  # a CSV's empty cell gives nothing
    for key in list(out):
        target = _LAB_NAMES.get(field_name(key))
        if target is None or target in given or (target == "side" and not _reads_as_side(out[key])):
            continue
        out[target] = out.pop(key)
        given.add(target)  # one lab name per field: a second is no field, and said so
    return out


def _reads_as_side(value) -> bool:
    return isinstance(value, str) and side_from_text(value) in ("r", "l")


def _unknown_columns(rows) -> set[str]:
    """The columns of the manifest's rows that are no TrialSpec field (a lab's age, comment, ...)."""
    return {str(k) for row in rows for k in row if field_name(k) not in _SPEC_KEYS}
_PATH_KEYS = ("kinematics", "external_loads", "inverse_dynamics", "joint_reaction", "muscle_forces")
_TEXT_KEYS = ("subject", "trial", "model", "side")
_NUMBER_KEYS = ("mass", "height", "oa_fraction")


def read_manifest(path: str | Path, refused: list | None = None) -> list[TrialSpec]:
    """Trials listed in a TOML or CSV manifest; relative paths are relative to the manifest.

    A row whose values are wrong (a mass out of range, a side that is neither knee, a missing
    file name) is an UnloaderError naming the manifest and line, or, with a ``refused`` list,
    appended there as a :class:`RefusedTrial` while the other rows are read (a batch then fails
    that trial alone). A manifest that is not one (no trials, not a table) is always an error.

    TOML: a ``[[trial]]`` array of tables with the :class:`TrialSpec` fields, and optional
    ``[subject.NAME]`` tables of per-subject overrides (``mass``, ``height``,
    ``oa_fraction``, ``model``, ``side``) applied to that subject's trials. CSV or TSV (``.csv``,
    ``.tsv`` or Excel's tab-delimited ``.txt``; UTF-8, an
    Excel byte-order mark is accepted, or UTF-16 with its byte-order mark as Excel's "Unicode Text"; cells separated by ``,``, ``;`` or tabs, told by the header
    line, :func:`csv_delimiter`): one row per trial, columns named as the TrialSpec fields; in a
    ``;`` or tab file a number may have a decimal comma (``72,6``, as a European Excel saves it).

    Example
    -------
    A TOML manifest::

        [subject.s01]
        mass = 72.6
        height = 1.80
        oa_fraction = 0.75
        side = "r"

        [[trial]]
        subject = "s01"
        trial = "walk1"
        model = "subject01"
        kinematics = "s01/walk1_ik.mot"
        external_loads = "s01/walk1_grf.xml"
    """
    path = Path(path)
    if path.suffix.lower() in (".csv", ".tsv", ".txt"):  # .txt: Excel's "Text (Tab delimited)"
        rows = _csv_rows(path)
        subjects: dict = {}
    else:
        document = read_toml(path, "a TOML manifest")
        trials, subjects = document.get("trial", []), document.get("subject", {})
        if not isinstance(trials, list) or not all(isinstance(row, dict) for row in trials):
            raise UnloaderError("'trial' must be an array of tables: [[trial]] ...", file=path)
        if not isinstance(subjects, dict) or not all(isinstance(v, dict) for v in subjects.values()):
            raise UnloaderError("'subject' must hold tables: [subject.NAME] ...", file=path)
        rows = [(None, row) for row in trials]
    if not rows:
        raise UnloaderError("the manifest lists no trials", file=path)
    rows = [(line, _normalised(row)) for line, row in rows]
    subjects = {name: _normalised(values) for name, values in subjects.items()}
    unknown = _unknown_columns([row for _, row in rows] + list(subjects.values()))
    if unknown:
        log.warning("%s: column(s) %s are no trial field: ignored (fields: %s)", path, ", ".join(sorted(unknown)),
                    ", ".join(sorted(_SPEC_KEYS)))
    _warn_without_side(path, [{**subjects.get(str(row.get("subject", "")), {}), **row} for _, row in rows])
    return _read_rows([(row, subjects.get(str(row.get("subject", "")), {}), path, line) for line, row in rows], refused)


def _warn_without_side(source: Path, rows: list[dict]) -> None:
    """One warning when trials give no braced side: they run the right knee (the default)."""
    unsided = [row for row in rows if row.get("side") in (None, "")]
    if unsided:
        which = f"{len(unsided)} of {len(rows)} trials give" if len(rows) > 1 else "gives"
        log.warning("%s %s no side: the right knee is braced (side = \"l\" for the left)", source, which)


def _subject_settings(subject_file: Path) -> dict:
    """A subject.toml's values under their field names; keys that are no trial field warned about."""
    subject = _normalised(read_toml(subject_file, "a subject.toml", MAX_TEXT_CONFIG_BYTES))
    unknown = _unknown_columns([subject])
    if unknown:
        log.warning("%s: key(s) %s are no trial field: ignored (fields: %s)", subject_file, ", ".join(sorted(unknown)),
                    ", ".join(sorted(_SPEC_KEYS)))
    _warn_without_side(subject_file, [subject])
    return subject


@dataclasses.dataclass(frozen=True)
class RefusedTrial:
    """A manifest row that names a trial but cannot be run as written: its names and why."""

    subject: str
    trial: str
    error: str  # one line: file, line and what is wrong


def _read_rows(rows: list[tuple], refused: list | None) -> list[TrialSpec]:
    """``_spec_from_row`` of each (row, overrides, file, line); a failing row raised, or kept in ``refused``."""
    specs = []
    for row, overrides, file, line in rows:
        try:
            specs.append(_spec_from_row(row, overrides, file, line))
        except UnloaderError as error:
            if refused is None:
                raise
            refused.append(RefusedTrial(str(row.get("subject", overrides.get("subject", "?"))),
                                        str(row.get("trial", "?")), str(error)))
    return specs


def csv_delimiter(header: str) -> str:
    """The cell separator of a manifest from its header line: ``,``, ``;`` (a European Excel's
    "CSV") or a tab, whichever splits the header most (no column name holds one); ``,`` for a
    one-column header.

    >>> csv_delimiter("subject;trial;mass"), csv_delimiter("subject\\ttrial"), csv_delimiter("a,b;c,d")
    (';', '\\t', ',')
    """
    counts = {delimiter: header.count(delimiter) for delimiter in (",", ";", "\t")}
    best = max(counts, key=counts.get)  # a tie: the first, ","
    return best if counts[best] else ","


_DECIMAL_COMMA = re.compile(r"^\s*[+-]?(\d+,\d*|,\d+)\s*$")


def _decimal_points(row: dict) -> dict:
    """``row`` with its number cells' decimal commas (``72,6``) as points; in a file whose cells are
    separated by ``;`` or tabs, a comma in a mass, height or OA fraction can only be a decimal one."""
    return {k: (v.replace(",", ".") if isinstance(v, str) and field_name(k) in _NUMBER_KEYS
                and _DECIMAL_COMMA.match(v) else v) for k, v in row.items()}


def _csv_rows(path: Path) -> list[tuple[int, dict]]:
    """(line, row) of a CSV/TSV manifest (separator from the header, :func:`csv_delimiter`); more
    cells than header columns is an error."""
    data = read_input_bytes(path, "a CSV manifest", MAX_TEXT_CONFIG_BYTES)
    utf16 = data.startswith((b"\xff\xfe", b"\xfe\xff"))  # Excel's "Unicode Text": UTF-16 with its byte-order mark
    try:
        text = data.decode("utf-16" if utf16 else "utf-8-sig")
    except UnicodeDecodeError:
        raise UnloaderError(f"not a CSV manifest: not {'UTF-16' if utf16 else 'UTF-8'} text", file=path) from None
    lines = text.splitlines()
    delimiter = csv_delimiter(lines[0] if lines else "")
    reader = csv.DictReader(lines, delimiter=delimiter)
    rows = []
    try:
        for row in reader:
            if None in row:
                raise UnloaderError("more cells than header columns", file=path, line=reader.line_num)
            rows.append((reader.line_num, row if delimiter == "," else _decimal_points(row)))
    except csv.Error as exc:
        raise UnloaderError(f"not a CSV manifest: {exc}", file=path, line=reader.line_num) from None
    if reader.fieldnames is not None and any(name is None or not name.strip() for name in reader.fieldnames):
        raise UnloaderError("a header column has no name", file=path, line=1)
    return rows


def _spec_from_row(row: dict, subject_overrides: dict, manifest: Path, line: int | None) -> TrialSpec:
    merged = {field_name(k): v for k, v in {**subject_overrides, **row}.items() if v not in ("", None)}
    merged = {k: v for k, v in merged.items() if k in _SPEC_KEYS}  # other columns: said once by the reader
    for required in ("subject", "trial", "kinematics", "external_loads"):  # mass: the model's; height: optional
        if required not in merged:
            raise UnloaderError(f"trial {row.get('trial', '?')!r} lacks {required!r}", file=manifest, line=line)
    merged.setdefault("mass", None)  # the model's total mass (pipeline.job.with_subject_mass)
    merged.setdefault("height", None)
    for key in (*_PATH_KEYS, *_TEXT_KEYS):
        if key in merged:
            merged[key] = _text(merged[key], key, manifest, line)
    for key in _PATH_KEYS:
        if merged.get(key):
            merged[key] = (manifest.parent / merged[key]).resolve()
    if isinstance(merged.get("side"), str):  # L, R, left, right: as labs write them
        merged["side"] = side_from_text(merged["side"])
    model = merged.get("model", "subject01")
    if model.endswith((".osim", ".urdf")):
        model = str((manifest.parent / model).resolve())
    merged["model"] = model
    for key in _NUMBER_KEYS:
        if merged.get(key) is not None:
            merged[key] = _number(merged[key], key, manifest, line)
    try:
        return TrialSpec(**merged)
    except UnloaderError as error:  # TrialSpec's own range checks: say which row set the value
        raise UnloaderError(error.message, file=manifest, line=line) from None


def _text(value, key: str, manifest: Path, line: int | None) -> str:
    """A text field; a TOML integer (``subject = 3``) is taken as its digits, a table or list is an error."""
    if isinstance(value, bool) or not isinstance(value, (str, int)):
        raise UnloaderError(f"{key!r} must be text, not {value!r}", file=manifest, line=line)
    text = str(value).strip()
    if "\x00" in text:
        raise UnloaderError(f"{key!r} holds a NUL character", file=manifest, line=line)
    return text


def _number(value, key: str, manifest: Path, line: int | None) -> float:
    if isinstance(value, bool) or not isinstance(value, (str, int, float)):
        raise UnloaderError(f"{key!r} must be a number, not {value!r}", file=manifest, line=line)
    try:
        number = float(value)
    except ValueError:
        raise UnloaderError(f"{key!r} must be a number, not {value!r}", file=manifest, line=line) from None
    if not math.isfinite(number):
        raise UnloaderError(f"{key!r} must be a finite number, not {value!r}", file=manifest, line=line)
    return number


# Folder names that say what a folder holds, not whose it is: a trial's subject is the folder above
# them (AddBiomechanics: <subject>/IK/<trial>_ik.mot; OpenCap: <session>/OpenSimData/Kinematics/<trial>.mot).
GENERIC_FOLDERS = frozenset({"ik", "kinematics", "ikresults", "ik_results", "inverse_kinematics", "results",
                             "opensimdata", "opensim", "motion", "motions", "mot", "id", "grf"})
# A trial's kinematics: <trial>_ik.mot or <trial>_ik.sto, case aside (OpenSim's examples write
# subject01_walk_IK.mot); OpenSim's IK reports beside them are no trial.
IK_NAME = re.compile(r"^(?P<stem>.+)_ik\.(?:mot|sto)$", re.IGNORECASE)
IK_REPORTS = re.compile(r"_ik_(?:marker_errors|model_marker_locations)\.sto$", re.IGNORECASE)
# A trial's ExternalLoads: <trial> then one of these, case aside (ours and OpenSim's examples' _grf and
# _external_loads, JAM's _ext_loads, AddBiomechanics' _external_forces); failing those, the one
# ExternalLoads .xml whose name holds the trial's name as a whole _-part (:func:`_loads_file`).
LOADS_SUFFIXES = ("_grf", "_external_loads", "_external_forces", "_ext_loads", "_externalloads", "_grf_loads")
LOADS_NAMES = tuple(f"{{stem}}{suffix}.xml" for suffix in LOADS_SUFFIXES)
# A subject folder's own model when it has no subject.toml: AddBiomechanics' names, best first.
MODEL_NAMES = ("match_markers_and_physics.osim", "final.osim", "optimized_scale_and_markers.osim",
               "match_markers_but_ignore_physics.osim", "unscaled_generic.osim")


def subject_from_path(kinematics: str | Path) -> str:
    """The subject a kinematics file belongs to: its folder, or the first folder above it whose name
    is not a generic one (``IK``, ``Kinematics``, ``OpenSimData``, ...).

    Example
    -------
    >>> subject_from_path("/data/S07/IK/walking1_ik.mot"), subject_from_path("/data/S07/walk_ik.mot")
    ('S07', 'S07')
    """
    folder = Path(kinematics).resolve().parent
    for candidate in (folder, *folder.parents):
        if candidate.name.lower() not in GENERIC_FOLDERS or candidate.parent == candidate:
            return candidate.name or folder.name
    return folder.name


def discover_cohort(root: str | Path, refused: list | None = None) -> list[TrialSpec]:
    """Trials in a directory tree, one folder per subject: ``ROOT/<subject>/`` (or ``ROOT`` itself
    when it is a subject folder with trials of its own: a cohort of one subject).

    A subject folder holds a ``subject.toml`` or, as AddBiomechanics writes it, an ``IK/`` folder
    and a model under ``Models/`` (one of :data:`MODEL_NAMES`, or the only ``.osim``).
    ``subject.toml`` gives ``model`` (a shipped model name or a path relative to the folder)
    and optionally ``mass`` (kg; default the model's total mass), ``height`` (m), ``oa_fraction``
    and ``side`` (the braced knee, r or l; ``knee`` or ``leg`` are read as ``side``; without one the
    right knee, with a warning; keys that are no trial field are warned about). Each ``<trial>_ik.mot`` or ``<trial>_ik.sto`` (case
    aside: ``walk_IK.mot``) in the folder or its ``IK/`` is a trial (another ``.mot``/``.sto``
    named as kinematics, ``ik_walk1.mot``, is skipped with a warning); beside it, in the folder or
    in ``ID/``, its ExternalLoads (required: ``<trial>`` then one of :data:`LOADS_SUFFIXES` and
    ``.xml``, case aside, or else the one ExternalLoads file whose name holds the trial's name as a
    ``_``-part; none: the trial is refused, naming the names tried and the ``.xml`` files there);
    its JointReaction, there or in any subfolder of the subject folder (``Results/``, ``JR/``)
    (``<t>_jr*.sto``, ``<t>_JR.sto``, ``<t>_ReactionLoads.sto`` or OpenSim's AnalyzeTool name
    ``<t>_JointReaction_ReactionLoads.sto``, where ``<t>`` has the trial's name as a
    ``_``-separated part: ``walk1``, ``DM_walk1``, ``walk1_so``, not ``walk10``; a
    JointReaction-looking file that no trial takes is warned about) and ``<trial>_so_force.sto``
    (muscle forces).
    """
    root = Path(root).resolve()  # rows hold absolute paths: read later relative to nothing
    rows = []
    folders = sorted((p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")), key=lambda p: _natural_key(p.name))
    if _is_subject_folder(root):  # the folder given is itself a subject's: a cohort of one
        folders = [root]
    for folder in folders:
        subject_file = folder / "subject.toml"
        trials = _trial_files(folder)
        if subject_file.is_file():
            subject = _subject_settings(subject_file)
        elif (folder / "IK").is_dir() and trials:
            subject = _subject_without_toml(folder, trials, refused)
            if subject is None:
                continue
        else:
            if trials:
                log.warning("%s: trial(s) %s but no subject.toml (nor IK/ and Models/, as AddBiomechanics "
                            "writes them): skipped", folder, ", ".join(ik.name for ik in trials[:5])
                            + (f" and {len(trials) - 5} more" if len(trials) > 5 else ""))
            continue
        rows.extend((row, {}, subject_file, None) for row in _subject_rows(folder, trials, subject, refused))
    if not rows and not refused:
        raise UnloaderError("no subject folders found: each needs a subject.toml beside its *_ik.mot trials "
                            "(or, as AddBiomechanics writes them, IK/*_ik.mot and Models/*.osim)", file=root)
    return _read_rows(rows, refused)


def _is_subject_folder(folder: Path) -> bool:
    """A folder holding trials of its own with a ``subject.toml``, or an AddBiomechanics ``IK/``."""
    return ((folder / "subject.toml").is_file() or (folder / "IK").is_dir()) and bool(_trial_files(folder))


def _subject_rows(folder: Path, trials: list[Path], subject: dict, refused: list | None) -> list[dict]:
    """The manifest rows of a subject folder's trials; a trial without ExternalLoads raised, or
    kept in ``refused``; one warning naming the JointReaction-looking files no trial took."""
    stems = [_trial_stem(ik) for ik in trials]
    rows = []
    for ik in trials:
        try:
            rows.append(_trial_row(folder, ik, subject, stems))
        except UnloaderError as error:
            if refused is None:
                raise
            refused.append(RefusedTrial(folder.name, _trial_stem(ik), str(error)))
    without = [row["trial"] for row in rows if "joint_reaction" not in row]
    taken = {Path(row["joint_reaction"]) for row in rows if "joint_reaction" in row}
    unused = [path for path in _joint_reaction_looking(folder) if path not in taken]
    if without and unused:
        log.warning("%s: JointReaction-looking file(s) %s go with no trial (looked for <t>_jr*.sto, "
                    "<t>_JointReaction_ReactionLoads.sto, ... with the trial's name as a whole _-part of <t>, in the "
                    "folder and its subfolders, one level down): %s run(s) on the estimated knee force", folder,
                    ", ".join(p.relative_to(folder).as_posix() for p in unused[:5])
                    + (f" and {len(unused) - 5} more" if len(unused) > 5 else ""), ", ".join(without))
    return rows


def _trial_files(folder: Path) -> list[Path]:
    """The trials' kinematics (:data:`IK_NAME`) of a subject folder and of its ``IK/``, in
    natural order of their trial names (walk2 before walk10)."""
    def by_trial(path: Path) -> list:
        return _natural_key(_trial_stem(path))

    return sorted(_kinematics_in(folder), key=by_trial) + sorted(_kinematics_in(folder / "IK"), key=by_trial)


def _kinematics_in(place: Path) -> list[Path]:
    """The files of ``place`` named as a trial's kinematics, one per trial (``.mot`` before ``.sto``,
    ``_ik`` before ``_IK``; the other skipped with a warning); a ``.mot``/``.sto`` that looks like
    kinematics (``ik`` a part of its name, or anything in ``IK/``) but is no trial name is warned about."""
    if not place.is_dir():
        return []
    chosen: dict[str, Path] = {}
    files = (p for p in place.iterdir() if not p.is_dir() and not p.name.startswith("."))  # a FIFO fails as a trial
    for path in sorted(files, key=lambda p: (p.suffix.lower() != ".mot", "_ik." not in p.name, p.name)):
        match = IK_NAME.match(path.name)
        if match is None:
            if _looks_like_kinematics(path):
                log.warning("%s: not a trial name (<trial>_ik.mot or <trial>_ik.sto): skipped", path)
            continue
        key = match["stem"].lower()
        if key in chosen:
            log.warning("%s: trial %r is %s already: skipped", path, match["stem"], chosen[key].name)
            continue
        chosen[key] = path
    return list(chosen.values())


def _looks_like_kinematics(path: Path) -> bool:
    """A ``.mot``/``.sto`` in an ``IK/`` folder or with ``ik`` as a part of its name (``ik_walk1.mot``,
    ``walk1_ik_filtered.mot``, ``walk1-IK.mot``), other than OpenSim's IK reports (:data:`IK_REPORTS`)."""
    if path.suffix.lower() not in (".mot", ".sto") or IK_REPORTS.search(path.name):
        return False
    return path.parent.name == "IK" or "ik" in re.split(r"[_\-. ]+", path.stem.lower())


def _natural_key(name: str) -> list:
    """Sort key of a name with its numbers by value: ``walk2`` < ``walk10``, ``s2`` < ``s10``."""
    parts = [(0, int(part), "") if part.isdigit() else (1, 0, part.lower()) for part in re.split(r"(\d+)", name)]
    return parts + [(2, 0, name)]  # case, then the name itself, decide ties


def _first_file(folders, names) -> Path | None:
    return next((f / n for n in names for f in folders if (f / n).is_file()), None)


def _trial_stem(ik: Path) -> str:
    return IK_NAME.match(ik.name)["stem"]


def _xml_files(place: Path) -> list[Path]:
    if not place.is_dir():
        return []
    return sorted((p for p in place.iterdir() if p.suffix.lower() == ".xml" and p.is_file()), key=lambda p: p.name)


def _is_external_loads(path: Path) -> bool:
    """Whether an ``.xml`` holds an OpenSim ``<ExternalLoads>`` (its first 64 kB)."""
    try:
        with path.open("rb") as file:
            return re.search(rb"<ExternalLoads[\s>]", file.read(65536)) is not None
    except OSError:
        return False


def _loads_file(folder: Path, places: list[Path], stem: str, stems: list[str]) -> Path:
    """A trial's ExternalLoads in ``places``: the first of :data:`LOADS_NAMES` (case aside), else the
    one ExternalLoads ``.xml`` whose name names the trial (:func:`_names_trial`) and no longer-named
    trial of the subject. UnloaderError naming the names tried and the ``.xml`` files there."""
    xmls = {place: _xml_files(place) for place in places}
    for name in LOADS_NAMES:
        wanted = name.format(stem=stem).lower()
        for place in places:
            found = [p for p in xmls[place] if p.name.lower() == wanted]
            if found:
                return min(found, key=lambda p: (p.name != name.format(stem=stem), p.name))
    mine = []
    for place in places:
        for path in xmls[place]:
            owners = [s for s in stems if _names_trial(path.stem, s)]
            if owners and max(owners, key=len) == stem and _is_external_loads(path):
                mine.append(path)
    if len(mine) == 1:
        return mine[0]
    where = ", ".join(_shown(folder.parent, p) + "/" for p in places if p.is_dir())
    if mine:
        raise UnloaderError(f"trial {stem!r}: {len(mine)} ExternalLoads files name it "
                            f"({', '.join(_shown(folder, p) for p in mine)}): rename the trial's own {stem}_grf.xml", file=folder)
    present = list(dict.fromkeys(p for place in places for p in xmls[place]))
    listed = ", ".join(_shown(folder, p) for p in present[:10]) + (f" and {len(present) - 10} more" if len(present) > 10 else "")
    raise UnloaderError(f"trial {stem!r} has no ExternalLoads file: tried {', '.join(n.format(stem=stem) for n in LOADS_NAMES)} "
                        f"(any case) and an ExternalLoads .xml naming {stem!r} in {where}; "
                        f".xml files there: {listed or 'none'}", file=folder)


def _shown(folder: Path, path: Path) -> str:
    """``path`` relative to the subject folder (``.`` for the folder itself)."""
    try:
        return path.relative_to(folder).as_posix()
    except ValueError:
        return str(path)


# A JointReaction file's name: the trial's (or OpenSim AnalyzeTool's tool) name, then one of these
# (case aside): <t>_jr.sto, <t>_jr_knee.sto, <t>_JR.sto, <t>_JointReaction_ReactionLoads.sto, <t>_ReactionLoads.sto
JR_NAME = re.compile(r"^(?P<tool>.+?)_(?:jr(?:_.*)?|jointreaction.*|reactionloads.*)\.sto$", re.IGNORECASE)


def _names_trial(tool_name: str, stem: str) -> bool:
    """Whether a file's leading name (``walk1``, ``walk1_static_opt``, ``DM_walk1``) names trial ``stem``:
    the stem itself, or the stem as a whole ``_``-separated part of it (``walk1`` does not name ``walk10``),
    case aside (``Walk1_JR.sto``)."""
    return f"_{stem.lower()}_" in f"_{tool_name.lower()}_"


def _joint_reaction_files(place: Path, stem: str, stems: list[str]) -> list[Path]:
    """The trial's JointReaction files in ``place``, best first: each a ``.sto`` named as :data:`JR_NAME`
    whose leading name names the trial (:func:`_names_trial`) and no other trial of the subject with a
    longer name (``walk1_2``'s file goes to trial ``walk1_2``, not ``walk1``); the trial's own name first."""
    if not place.is_dir():
        return []
    mine = []
    for path in sorted(place.glob("*.sto"), key=lambda p: p.name):
        match = JR_NAME.match(path.name)
        if match is None:
            continue
        tool = match["tool"]
        owners = [s for s in stems if _names_trial(tool, s)]
        if owners and max(owners, key=len) == stem:
            mine.append((tool != stem, not path.name.lower().endswith("_reactionloads.sto"), path))
    return [path for *_, path in sorted(mine)]


def _joint_reaction_places(folder: Path, places: list[Path]) -> list[Path]:
    """Where a trial's JointReaction file may be: ``places`` (beside its IK, the subject folder,
    ``ID/``), then every subfolder of the subject folder in natural order (AnalyzeTool's
    ``Results/``, a lab's ``JR/``); one level down only."""
    subfolders = sorted((p for p in folder.iterdir() if p.is_dir() and not p.name.startswith(".")),
                        key=lambda p: _natural_key(p.name))
    return list(dict.fromkeys([*places, *subfolders]))


def _joint_reaction_looking(folder: Path) -> list[Path]:
    """Every ``.sto`` under the subject folder (any depth, hidden folders aside) named as :data:`JR_NAME`."""
    found = [p for p in folder.rglob("*.sto") if JR_NAME.match(p.name) and p.is_file()
             and not any(part.startswith(".") for part in p.relative_to(folder).parts)]
    return sorted(found, key=lambda p: _natural_key(p.relative_to(folder).as_posix()))


def _trial_row(folder: Path, ik: Path, subject: dict, stems: list[str] | None = None) -> dict:
    """A manifest row of one trial (absolute paths) from the files found beside its IK; ``stems``:
    the subject's trials (to tell whose an AnalyzeTool JointReaction file is). UnloaderError when
    no ExternalLoads file is found."""
    stem = _trial_stem(ik)
    stems = stems or [stem]
    places = list(dict.fromkeys([ik.parent, folder, folder / "ID"]))
    row = {
        "subject": folder.name,
        "trial": stem,
        "kinematics": str(ik),
        "external_loads": str(_loads_file(folder, places, stem, stems)),
        **subject,
    }
    found = [jr for place in _joint_reaction_places(folder, places) for jr in _joint_reaction_files(place, stem, stems)]
    if found:
        row["joint_reaction"] = str(found[0])
        if len(found) > 1:
            log.warning("%s/%s: JointReaction files %s: using %s", folder.name, stem,
                        ", ".join(_shown(folder, p) for p in found), _shown(folder, found[0]))
    so = _first_file(places, [f"{stem}_so_force.sto"])
    if so is not None:
        row["muscle_forces"] = str(so)
    return row


def _subject_without_toml(folder: Path, trials: list[Path], refused: list | None) -> dict | None:
    """``{"model": ...}`` of an AddBiomechanics-style subject folder, from its ``Models/`` (or the
    folder's only ``.osim``); None (its trials refused) when no single model is found."""
    models = sorted(folder.glob("Models/*.osim")) or sorted(folder.glob("*.osim"))
    by_name = {m.name: m for m in models}
    chosen = next((by_name[n] for n in MODEL_NAMES if n in by_name), models[0] if len(models) == 1 else None)
    if chosen is not None:
        _warn_without_side(folder, [{}])
        return {"model": str(chosen)}
    why = (f"{folder}: no subject.toml and no model in Models/" if not models else
           f"{folder}: no subject.toml, and Models/ holds {len(models)} models ({', '.join(by_name)}): "
           "name one in a subject.toml (model = \"Models/....osim\")")
    if refused is None:
        raise UnloaderError(why)
    refused.extend(RefusedTrial(folder.name, _trial_stem(ik), why) for ik in trials)
    return None


def check_cohort(specs: list[TrialSpec]) -> None:
    """UnloaderError unless every trial has its own, plain ``<subject>/<trial>`` output name."""
    seen: set[tuple[str, str]] = set()
    for spec in specs:
        for label, name in (("subject", spec.subject), ("trial", spec.trial)):
            if not name or name in (".", "..") or "/" in name or "\\" in name or name.startswith("."):
                raise UnloaderError(f"{label} name {name!r} cannot be a folder or file name")
        key = (safe_component(spec.subject).lower(), safe_component(spec.trial).lower())  # one file per trial
        if key in seen:
            raise UnloaderError(f"trial {spec.subject}/{spec.trial} is listed twice")
        seen.add(key)
