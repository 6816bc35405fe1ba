"""The run configuration: every physical parameter of every stage, with units and sources.

Each stage declares its own frozen dataclass of parameters (fields made with
:func:`pipeline.params.param`, so each carries a unit, a meaning and a source). This module
composes them into one :class:`RunConfig`, reads it from TOML (any subset of sections and
keys; the rest keep their documented defaults), writes it back, and renders the documented
defaults (``unloader config``). The resolved configuration is saved with every result.

A TOML file looks like::

    [dynamics.filter]
    cutoff_hz = 6.0

    [contact]
    h_s1_m = 0.0005
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import numbers
import tomllib
from pathlib import Path
from typing import Any

import tomli_w

from pipeline.errors import MAX_TEXT_CONFIG_BYTES, UnloaderError, read_input_bytes
from pipeline.files import atomic_write_text

# section name -> (module, dataclass); a stage's section appears once its module exists.
SECTIONS: dict[str, tuple[str, str]] = {
    "gait": ("pipeline.ingest", "GaitEventConfig"),
    "brace": ("pipeline.model.brace", "BraceConfig"),
    "model": ("pipeline.model.knee", "ModelConfig"),
    "dynamics": ("pipeline.dynamics", "DynamicsConfig"),
    "contact": ("pipeline.contact", "ContactConfig"),
    "unloading": ("pipeline.unloading", "UnloadingConfig"),
    "control": ("pipeline.control", "ControlConfig"),
}


# No parameter of any stage is near these in SI units (the largest, the bone stiffness K2,
# is ~1e9 N/m^1.5): larger values are typing mistakes that would overflow (1e308 kg makes
# BW infinite) or ask for absurd arrays.
MAX_PARAMETER_MAGNITUDE = 1e15
MAX_INTEGER_PARAMETER = 2**31 - 1


def _section_classes() -> dict[str, type]:
    classes = {}
    for section, (module_name, class_name) in SECTIONS.items():
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            if exc.name != module_name:  # the stage exists but a dependency is missing: a bug
                raise
            continue
        cls = getattr(module, class_name, None)
        if cls is not None:
            classes[section] = cls
    return classes


@dataclasses.dataclass(frozen=True)
class RunConfig:
    """The parameters of every stage, one frozen dataclass per section."""

    sections: dict[str, Any]

    def __getattr__(self, name: str) -> Any:
        try:
            return self.__dict__["sections"][name]
        except KeyError:
            raise AttributeError(name) from None

    def to_dict(self) -> dict[str, Any]:
        return {name: dataclasses.asdict(value) for name, value in self.sections.items()}

    def replace(self, section: str, **changes: Any) -> "RunConfig":
        """A copy with some parameters of one section changed (dotted names for nested ones)."""
        updated = _apply(self.sections[section], changes, where=f"[{section}]", file=None)
        return RunConfig({**self.sections, section: updated})


def default_config() -> RunConfig:
    """Every stage's documented defaults.

    Example
    -------
    >>> cfg = default_config()
    >>> isinstance(cfg.to_dict(), dict)
    True
    """
    return RunConfig({name: cls() for name, cls in _section_classes().items()})


def _apply(instance: Any, changes: dict[str, Any], *, where: str, file: Path | None) -> Any:
    """A copy of the dataclass ``instance`` with ``changes`` applied, checking names and types."""
    fields = {f.name: f for f in dataclasses.fields(instance)}
    updates = {}
    for key, value in changes.items():
        if key not in fields:
            known = ", ".join(sorted(fields))
            raise UnloaderError(f"unknown parameter {key!r} in {where} (known: {known})", file=file)
        current = getattr(instance, key)
        if dataclasses.is_dataclass(current):
            if not isinstance(value, dict):
                raise UnloaderError(f"{where}.{key} must be a table of parameters", file=file)
            updates[key] = _apply(current, value, where=f"{where}.{key}", file=file)
        else:
            updates[key] = _coerce(current, value, where=f"{where}.{key}", file=file)
    try:
        return dataclasses.replace(instance, **updates)
    except UnloaderError as error:  # a stage's own range checks: say which file set the value
        if file is None or error.file is not None:
            raise
        raise UnloaderError(f"{error.message} ({where})", file=file) from None


def _coerce(current: Any, value: Any, *, where: str, file: Path | None) -> Any:
    if isinstance(current, numbers.Real) and not isinstance(current, (bool, int)):
        current = float(current)  # numpy floats count as floats
    if isinstance(current, bool) or isinstance(value, bool):
        if not isinstance(value, bool) or not isinstance(current, bool):
            raise UnloaderError(f"{where} must be {type(current).__name__}, got {value!r}", file=file)
        return value
    if isinstance(current, float) and isinstance(value, (int, float)):
        if math.isnan(value):  # ±inf is meaningful (an open time window), NaN never is
            raise UnloaderError(f"{where} must be a number, not nan", file=file)
        if math.isinf(value) and not math.isinf(current):
            raise UnloaderError(f"{where} must be finite (only an open time window may be infinite), not {value}", file=file)
        if math.isfinite(value) and abs(value) > MAX_PARAMETER_MAGNITUDE:
            raise UnloaderError(f"{where} = {value:g} is beyond any physical value here (|x| <= {MAX_PARAMETER_MAGNITUDE:g} in SI)", file=file)
        return float(value)
    if isinstance(current, int) and isinstance(value, int) and abs(value) > MAX_INTEGER_PARAMETER:
        raise UnloaderError(f"{where} = {value} is too large (|n| <= {MAX_INTEGER_PARAMETER})", file=file)
    if isinstance(current, (tuple, list)) and isinstance(value, list):
        kinds = {type(v) for v in current}
        numeric = kinds <= {int, float} and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        if kinds and not (numeric or all(type(v) in kinds for v in value)):
            raise UnloaderError(f"{where} must be a list like {list(current)!r}, got {value!r}", file=file)
        return type(current)(value)
    if current is not None and not isinstance(value, type(current)):
        raise UnloaderError(f"{where} must be {type(current).__name__}, got {value!r}", file=file)
    return value


def load_config(path: str | Path | None) -> RunConfig:
    """Defaults overridden by the TOML file at ``path`` (None: the defaults alone).

    Unknown sections or parameters and wrong types are errors naming the file and the key.
    """
    config = default_config()
    if path is None:
        return config
    path = Path(path)
    document = read_toml(path, "a TOML config file")
    sections = dict(config.sections)
    for name, changes in document.items():
        if name not in sections:
            raise UnloaderError(f"unknown section [{name}] (known: {', '.join(sections)})", file=path)
        if not isinstance(changes, dict):
            raise UnloaderError(f"[{name}] must be a table", file=path)
        sections[name] = _apply(sections[name], changes, where=f"[{name}]", file=path)
    return RunConfig(sections)


def read_toml(path: str | Path, kind: str, limit: int = MAX_TEXT_CONFIG_BYTES) -> dict[str, Any]:
    """A user's TOML file as a dict; unreadable, larger than ``limit`` bytes, not UTF-8 (an
    Excel byte-order mark is accepted), nested too deep or not TOML is an UnloaderError."""
    raw = read_input_bytes(path, kind, limit)
    try:
        return tomllib.loads(raw.decode("utf-8-sig"))
    except RecursionError:
        raise UnloaderError(f"not {kind}: tables or arrays nested too deep", file=path) from None
    except UnicodeDecodeError:
        raise UnloaderError(f"not {kind}: not UTF-8 text", file=path) from None
    except tomllib.TOMLDecodeError as exc:
        raise UnloaderError(f"not valid TOML: {exc}", file=path) from None


def _plain(value: Any) -> Any:
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _field_default(f: dataclasses.Field):
    """A dataclass field's default value (``dataclasses.MISSING`` when it has none)."""
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:  # type: ignore[misc]
        return f.default_factory()  # type: ignore[misc]
    return dataclasses.MISSING


def config_to_toml(config: RunConfig, *, documented: bool = True) -> str:
    """TOML text of ``config``; with ``documented`` each key is preceded by its unit, meaning and source."""
    lines: list[str] = []

    def emit(instance: Any, table: str) -> None:
        nested = []
        lines.append(f"[{table}]")
        doc = (type(instance).__doc__ or "").strip().splitlines()
        if documented and doc:
            lines.insert(len(lines) - 1, f"# {doc[0]}")
        for f in dataclasses.fields(instance):
            value = getattr(instance, f.name)
            if dataclasses.is_dataclass(value):
                nested.append((value, f"{table}.{f.name}"))
                continue
            if documented:
                meta = f.metadata
                text = " ".join(str(meta.get("doc", "")).split())
                unit = meta.get("unit", "")
                comment = f"{text} [{unit}]" if unit else text
                if comment:
                    lines.append(f"# {comment}")
                source = " ".join(str(meta.get("source", "")).split())
                default = _field_default(f)
                if default is not dataclasses.MISSING and value != default:
                    lines.append(f"#   set by the configuration (default {_plain(default)!r}"
                                 + (f", source: {source})" if source else ")"))
                elif source:
                    lines.append(f"#   source: {source}")
            if value is None:  # TOML has no null: an absent key keeps the default
                if documented:
                    lines.append(f"# {f.name} = (unset)")
                continue
            lines.append(tomli_w.dumps({f.name: _plain(value)}).strip())
        lines.append("")
        for value, name in nested:
            emit(value, name)

    for name, instance in config.sections.items():
        emit(instance, name)
    return "\n".join(lines)


def save_config(config: RunConfig, path: str | Path) -> Path:
    """Write the resolved configuration as documented TOML (readable by :func:`load_config`)."""
    path = Path(path)
    return atomic_write_text(path, config_to_toml(config))
