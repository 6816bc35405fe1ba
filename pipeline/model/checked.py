"""A model loaded from a user's file, checked: one clear error for what the parsers would let through.

:func:`load_checked_model` wraps :func:`pipeline.model.load_model` for models named by users
(``unloader run --model``, manifests): a URDF is read through the checked reader first (no DTD
or entities, finite numbers), and a malformed file or a non-finite or negative mass or inertia
becomes one :class:`~pipeline.errors.UnloaderError` naming the model.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from pipeline.errors import UnloaderError

_URDF_NUMBERS = re.compile(r'\b(value|xyz|rpy|ixx|ixy|ixz|iyy|iyz|izz|lower|upper|effort|velocity|scale)\s*=\s*"([^"]*)"')


def check_urdf_text(path) -> None:
    """A URDF read through the checked reader: no DTD or entities (URDFs use none; an entity
    bomb would expand in an XML parser) and every numeric attribute finite (urdfdom skips an
    inertial it cannot parse, leaving a massless link, and says so only on stderr)."""
    from pipeline.errors import read_input_bytes

    text = read_input_bytes(path, "a URDF model").decode("utf-8", errors="replace")
    if "<!DOCTYPE" in text or "<!ENTITY" in text:
        raise UnloaderError("declares a DOCTYPE or entities, which URDF models do not use", file=path)
    for match in _URDF_NUMBERS.finditer(text):
        for token in match.group(2).split():
            try:
                finite = math.isfinite(float(token))
            except ValueError:
                finite = False
            if not finite:
                line = text.count("\n", 0, match.start()) + 1
                raise UnloaderError(f"{match.group(1)}={match.group(2)!r} is not finite numbers", file=path, line=line)


def load_checked_model(model: str, **options):
    """:func:`pipeline.model.load_model`, with a malformed model file (a word where a number
    belongs, a truncated URDF, a sidecar missing keys) and non-finite or negative masses and
    inertias turned into one UnloaderError naming the model."""
    from pipeline.model import load_model

    if str(model).endswith(".urdf"):
        from pipeline.errors import MAX_TEXT_CONFIG_BYTES, check_input_file
        from pipeline.model.loader import sidecar_path

        check_urdf_text(model)
        if sidecar_path(Path(model)).exists():
            check_input_file(sidecar_path(Path(model)), "a model sidecar", MAX_TEXT_CONFIG_BYTES)
    try:
        kmodel = load_model(model, **options)
    except (KeyError, IndexError, TypeError, ValueError, RuntimeError, AttributeError) as exc:
        reason = f"{type(exc).__name__} {exc}" if isinstance(exc, (KeyError, IndexError)) else str(exc)
        raise UnloaderError(f"cannot build the model: {reason.splitlines()[0] if reason else type(exc).__name__}", file=model) from None
    if kmodel.model.njoints < 2:
        raise UnloaderError("the model has no joints: nothing moves", file=model)
    memo = getattr(kmodel, "_memo", {})
    if memo.get("inertias_checked"):  # this load's inertias passed already (a cached load's copy: the same ones)
        return kmodel
    for name, inertia in zip(kmodel.model.names, kmodel.model.inertias):
        values = np.concatenate([[inertia.mass], inertia.lever, inertia.inertia.ravel()])
        if not np.isfinite(values).all() or inertia.mass < 0:
            raise UnloaderError(f"body of joint {name!r} has a non-finite or negative mass or inertia", file=model)
    memo["inertias_checked"] = True
    return kmodel
