"""Explicit conversions between a file's space and Blender space (Z up, metres).

``bvh.read`` keeps the file's axes and units; nothing converts implicitly.
``to_blender`` rotates the whole motion with the axis mapping Blender's own importer
uses (``axis_forward``/``axis_up``, by default ``-Z``/``Y`` as in io_anim_bvh) and
scales it, with the scale given or guessed from the skeleton's height.
"""

from __future__ import annotations

import math

import numpy as np

from . import quat
from .motion import Motion

# Units a mocap file is likely to be in, metres per unit.  "cmu" is the cgspeed
# conversion of the CMU database (inches / 0.45).
KNOWN_UNITS = (
    ("m", 1.0),
    ("dm", 0.1),
    ("cm", 0.01),
    ("mm", 0.001),
    ("in", 0.0254),
    ("ft", 0.3048),
    ("cmu", 0.0254 / 0.45),
)
TYPICAL_HEIGHT_M = 1.7
PLAUSIBLE_HEIGHT_M = (1.0, 2.3)

_VEC = {
    "X": (1.0, 0.0, 0.0), "Y": (0.0, 1.0, 0.0), "Z": (0.0, 0.0, 1.0),
    "-X": (-1.0, 0.0, 0.0), "-Y": (0.0, -1.0, 0.0), "-Z": (0.0, 0.0, -1.0),
}


def _axis_vec(name: str) -> np.ndarray:
    key = name.upper().replace("+", "")
    if key not in _VEC:
        raise ValueError(f"axis must be one of X, Y, Z, -X, -Y, -Z, got {name!r}")
    return np.array(_VEC[key])


def axis_name(v) -> str:
    v = np.asarray(v, dtype=float)
    i = int(np.argmax(np.abs(v)))
    return ("-" if v[i] < 0 else "") + "XYZ"[i]


def axis_conversion(from_forward="-Z", from_up="Y", to_forward="Y", to_up="Z") -> np.ndarray:
    """The 3x3 rotation taking ``from_forward``/``from_up`` to ``to_forward``/``to_up``.

    Same mapping as ``bpy_extras.io_utils.axis_conversion``.
    """
    fs, us = _axis_vec(from_forward), _axis_vec(from_up)
    ft, ut = _axis_vec(to_forward), _axis_vec(to_up)
    if abs(fs @ us) > 0.5 or abs(ft @ ut) > 0.5:
        raise ValueError("forward and up must be different axes")
    src = np.stack((fs, us, np.cross(fs, us)), axis=1)
    dst = np.stack((ft, ut, np.cross(ft, ut)), axis=1)
    return dst @ src.T


def guess_scale(motion: Motion) -> tuple:
    """``(metres per unit, unit name)`` guessed from the skeleton's rest height.

    Picks the known unit that makes the figure a plausible human height, closest to
    1.7 m; if none does, scales the figure to 1.7 m (unit name "guessed").
    """
    h = motion.figure_height()
    if motion.unit == "m":
        return 1.0, "m"
    if not h > 0:
        return 1.0, "m"
    lo, hi = PLAUSIBLE_HEIGHT_M
    best = None
    for name, s in KNOWN_UNITS:
        hm = h * s
        if lo <= hm <= hi:
            err = abs(math.log(hm / TYPICAL_HEIGHT_M))
            if best is None or err < best[0]:
                best = (err, s, name)
    if best is not None:
        return best[1], best[2]
    return TYPICAL_HEIGHT_M / h, "guessed"


def transform(motion: Motion, rotation: np.ndarray, scale: float = 1.0, *, up=None, unit=None) -> Motion:
    """A new Motion with the whole figure rotated by ``rotation (3, 3)`` and scaled.

    Offsets, translations and End Sites are rotated and scaled; local rotations are
    conjugated, so world positions become ``scale * rotation @ p``.  ``up`` and
    ``unit`` label the result (by default the image of the old up axis, same unit).
    """
    rot = np.asarray(rotation, dtype=float)
    qm = quat.from_matrix(rot)
    skel = motion.skeleton.copy()
    skel.offsets = scale * skel.offsets @ rot.T
    skel.end_sites = scale * skel.end_sites @ rot.T
    translations = scale * motion.translations @ rot.T
    rotations = quat.sandwich(qm, motion.rotations)
    new_up = up if up is not None else axis_name(rot @ motion.up_vector).lstrip("-")
    fwd = axis_name(rot @ _axis_vec(motion.forward))
    return motion.replace(skeleton=skel, translations=translations, rotations=quat.normalize(rotations),
                          up=new_up, unit=unit or motion.unit, forward=fwd)


def to_blender(motion: Motion, scale="auto", axis_forward="-Z", axis_up="Y") -> Motion:
    """Convert a file-space Motion to Blender space: Z up, metres.

    ``scale`` is metres per file unit, or "auto" to guess it (:func:`guess_scale`).
    ``axis_forward``/``axis_up`` name the file's axes that become Blender's +Y and +Z,
    as the options of Blender's BVH importer do (defaults ``-Z`` and ``Y``).
    """
    if scale == "auto":
        scale, _ = guess_scale(motion)
    rot = axis_conversion(axis_forward, axis_up, "Y", "Z")
    return transform(motion, rot, float(scale), up="Z", unit="m")
