"""Is the depth unit right? A wrong unit (YCB-Video's 0.1 mm read as millimetres) otherwise fails
silently: every point lands 10x too far, outside the work space, and segmentation finds nothing.

``check_depth_units`` looks at the median valid depth under the assumed scale. Outside the working
range it warns (``DepthUnitWarning``, one line: median seen, unit assumed, likely fix) or, in strict
mode, raises ``InputError``. The likely unit is the first (most common) of ``UNIT_CANDIDATES`` that
puts the median where table tops are recorded (``DepthCheckConfig.plausible``); depth whose values are
all multiples of 8 is bit-shifted (OpenNI's raw depth << 3) and gets 1/8 mm.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from kinrec.errors import InputError

__all__ = ["SHIFTED_SCALE", "UNIT_CANDIDATES", "DepthCheckConfig", "DepthUnitWarning", "check_depth_units",
           "likely_scale"]


class DepthUnitWarning(UserWarning):
    """The depth read under the assumed unit lies outside any RGB-D camera's working range."""


@dataclass(frozen=True)
class DepthCheckConfig:
    """When depth looks like the wrong unit."""

    near: float = 0.15
    """Metres. Closer than every consumer RGB-D camera measures (Kinect v1 ~0.45 m, RealSense D4xx ~0.1-0.3 m):
    a median below it means units far smaller than assumed (e.g. metres written as millimetres)."""
    far: float = 6.0
    """Metres. The far end of Kinect v1/v2 and PrimeSense ranges (4-6 m); a table-top median beyond it
    means units larger than assumed (YCB-Video's 0.1 mm read as 1 mm puts a 0.9 m table at 9 m)."""
    plausible: tuple[float, float] = (0.3, 3.0)
    """Metres. A suggested unit must put the median here: where table-top scenes are recorded."""


# (metres per unit, name) tried when the assumed unit fails, most common first: OpenNI/RealSense/
# Azure Kinect/GraspNet millimetres, YCB-Video/T-LESS/BOP 0.1 mm, RealSense L515 0.25 mm, centimetres.
UNIT_CANDIDATES: tuple[tuple[float, str], ...] = (
    (0.001, "1 mm"),
    (0.0001, "0.1 mm"),
    (0.00025, "0.25 mm"),
    (0.01, "1 cm"),
)
SHIFTED_SCALE = 0.000125  # OpenNI's raw depth: millimetres shifted left by 3 bits


def likely_scale(median_units: float, *, shifted: bool = False,
                 config: DepthCheckConfig = DepthCheckConfig()) -> tuple[float, str] | None:
    """The most common unit (metres per unit, name) of ``UNIT_CANDIDATES`` that puts ``median_units``
    within ``config.plausible``, or None. ``shifted``: the values are all multiples of 8 (bit-shifted)."""
    lo, hi = config.plausible
    if shifted and lo <= median_units * SHIFTED_SCALE <= hi:
        return SHIFTED_SCALE, "1/8 mm (depth shifted left by 3 bits)"
    return next(((s, n) for s, n in UNIT_CANDIDATES if lo <= median_units * s <= hi), None)


def _unit_name(scale: float) -> str:
    known = {s: n for s, n in UNIT_CANDIDATES}
    return known.get(scale, f"{scale:g} m")


def check_depth_units(depth: np.ndarray, depth_scale: float, source: str | Path | None = None, *,
                      strict: bool = False, config: DepthCheckConfig = DepthCheckConfig()) -> str | None:
    """Warn (or with ``strict`` raise) when depth under ``depth_scale`` lies outside the working range.

    Args:
        depth: (H, W) integer depth units, 0 = no reading.
        depth_scale: metres per unit assumed.
        source: the depth file, named in the message.
        strict: raise ``InputError`` instead of warning.

    Returns the message given (None when the depth looks right or there is no reading at all).
    """
    values = np.asarray(depth).reshape(-1)
    values = values[values > 0]
    if len(values) == 0:
        return None
    median_units = float(np.median(values))
    median_m = median_units * depth_scale
    if config.near <= median_m <= config.far:
        return None
    shifted = bool(np.all(values % 8 == 0)) and median_units >= 8
    guess = likely_scale(median_units, shifted=shifted, config=config)
    fix = (f"looks like {guess[1]} units: try --depth-scale {guess[0]:g}" if guess is not None
           else "give the unit with --depth-scale (metres per depth unit)")
    side = "nearer" if median_m < config.near else "farther"
    message = (f"median depth {median_m:.3g} m assuming {_unit_name(depth_scale)} per unit ({side} than the "
               f"{config.near:g}-{config.far:g} m an RGB-D camera measures); {fix}")
    if strict:
        raise InputError(message, source)
    warnings.warn(f"{source}: {message}" if source is not None else message, DepthUnitWarning, stacklevel=3)
    return message
