"""The scene's error type and the validators its dataclasses share.

Every scene module imports these from here (not from :mod:`warpvofdp.scene.core`), so the
optional physics modules that :class:`~warpvofdp.scene.core.Scene` validates with need no
import back into it.
"""
from __future__ import annotations

import math

#: the six faces of the box, in the order of the boundary arrays (side index 0..5)
FACE_NAMES = ("x_lo", "x_hi", "y_lo", "y_hi", "z_lo", "z_hi")


class SceneError(ValueError):
    """An invalid scene value.  ``field`` is the dotted path of the culprit."""

    def __init__(self, field_name: str, reason: str):
        self.field = field_name
        self.reason = reason
        super().__init__(f"{field_name}: {reason}")


def _positive(name: str, value: float) -> None:
    if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
        raise SceneError(name, f"must be a positive finite number (got {value!r})")


def _finite_vector(name: str, value) -> tuple[float, float, float]:
    try:
        vec = tuple(float(x) for x in value)
    except (TypeError, ValueError):
        raise SceneError(name, f"must be a 3-vector (got {value!r})") from None
    if len(vec) != 3 or not all(math.isfinite(x) for x in vec):
        raise SceneError(name, f"must be a finite 3-vector (got {value!r})")
    return vec
