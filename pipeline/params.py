"""Declaring physical parameters: a default, its unit, what it means and where it comes from.

Each stage declares its parameters as a frozen dataclass whose fields use :func:`param`;
``pipeline.config`` composes those dataclasses into the run configuration, reads and writes
TOML, and prints the documented defaults (``unloader config``).
"""

from __future__ import annotations

import dataclasses
from typing import Any


def param(default: Any, unit: str = "", doc: str = "", source: str = "") -> Any:
    """A dataclass field with its unit, meaning and literature source as metadata.

    Example
    -------
    >>> import dataclasses
    >>> @dataclasses.dataclass(frozen=True)
    ... class Demo:
    ...     cutoff_hz: float = param(6.0, "Hz", "low-pass cutoff")
    >>> dataclasses.fields(Demo)[0].metadata["unit"]
    'Hz'
    """
    metadata = {"unit": unit, "doc": doc, "source": source}
    if isinstance(default, (list, dict)):
        return dataclasses.field(default_factory=lambda: type(default)(default), metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def quantity(unit: str, doc: str = "", frame: str = "", default: Any = dataclasses.MISSING,
             default_factory: Any = dataclasses.MISSING) -> Any:
    """A dataclass field for a stage output array, with its unit (and frame) as metadata.

    The results file copies ``unit`` and ``frame`` into the HDF5 dataset's attributes.

    Example
    -------
    >>> import dataclasses, numpy as np
    >>> @dataclasses.dataclass
    ... class Out:
    ...     force: np.ndarray = quantity("N", "compressive knee force", frame="tibia_r")
    >>> dataclasses.fields(Out)[0].metadata["frame"]
    'tibia_r'
    """
    return dataclasses.field(default=default, default_factory=default_factory,
                             metadata={"unit": unit, "doc": doc, "frame": frame})
