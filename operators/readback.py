"""Reading animation back: an armature's action and slot as a core Motion.

The inverse of :mod:`.keys`: ``q = B basis B^-1`` and ``t = rest_offset + B location``
per bone.  This reads the action's own data; constraints, drivers and the NLA are not
applied.
"""

from __future__ import annotations

import dataclasses

import bpy

import numpy as np

from ..painanim import pose
from ..painanim.motion import Motion
from .keys import channelbag_for
from .rig import Rig, rig_from_armature
from .scene import scene_fps


def animates_bones(action, bone_names) -> bool:
    """Whether any of ``action``'s curves (in any slot) drives one of ``bone_names``."""
    names = set(bone_names)
    for slot in action.slots:
        cb = channelbag_for(action, slot)
        if cb is None:
            continue
        for fc in cb.fcurves:
            p = fc.data_path
            if p.startswith('pose.bones["') and p[len('pose.bones["'):].split('"]')[0] in names:
                return True
    return False


def read_motion(ob, action=None, slot=None, *, rig: Rig = None, frame_range=None, fps=None) -> Motion:
    """Read an armature's animation (an action and slot) back into a core Motion.

    Defaults to the object's active action and slot (ValueError if it has none).
    Samples every integer frame in ``frame_range`` (default the action's keyed range);
    curves keyed once per frame are read directly, anything else is evaluated.
    Constraints, drivers and the NLA are not applied: this is the action's own data.
    ``fps`` defaults to the scene's.  Nothing in the scene changes.
    """
    rig = rig or rig_from_armature(ob)
    action, slot = _action_and_slot(ob, action, slot)
    if rig.reader is not None:  # a control rig: its controls' keys give the deforming bones' motion
        return rig.reader(action, slot, frame_range, fps)
    cb = channelbag_for(action, slot) if slot is not None else None
    if frame_range is None:
        lo, hi = action.frame_range
        frame_range = (int(round(lo)), int(round(hi)))
    f0, f1 = frame_range
    frames = np.arange(f0, f1 + 1, dtype=float)
    skel = rig.skeleton
    quats, loc, has_loc, euler, axis_angle = _bone_channels(list(cb.fcurves) if cb is not None else [], skel.names,
                                                            frames)
    pbs = ob.pose.bones
    eulers = {j: (e, pbs[skel.names[j]].rotation_mode) for j, e in euler.items()}
    translations, rotations = pose.motion_from_channels(skel, rig.rest_q, quats, loc, has_loc, eulers, axis_angle)
    moving = has_loc & (np.ptp(translations, axis=0).max(axis=1) > 1e-9)
    if np.any(moving & ~skel.position_channels):   # a keyed bone that travels (a Hips under a still root)
        skel = dataclasses.replace(skel, position_channels=skel.position_channels | moving)
    if fps is None:
        fps = scene_fps(bpy.context.scene)
    return Motion(skel, translations, rotations, fps=fps, up=rig.up, unit=rig.unit, forward="-Y",
                  name=action.name)


def _action_and_slot(ob, action, slot):
    """``(action, slot)`` to read: the object's active ones when ``action`` is None, and
    the action's first slot (or None) when no slot is given."""
    if action is None:
        ad = ob.animation_data
        if ad is None or ad.action is None:
            raise ValueError(f"{ob.name!r} has no active action")
        action = ad.action
        slot = ad.action_slot if slot is None else slot
    if slot is None:
        slot = action.slots[0] if len(action.slots) else None
    return action, slot


def _bone_channels(fcurves, names, frames: np.ndarray) -> tuple:
    """The pose-bone channels ``fcurves`` key for the bones ``names``, at ``frames``.

    Returns ``(quaternions (F, J, 4), locations (F, J, 3), has_location (J,), eulers,
    axis_angles)`` as :func:`painanim.pose.motion_from_channels` takes them (identity
    and zero where nothing is keyed; ``eulers``/``axis_angles`` map a joint to its
    ``(F, 3)``/``(F, 4)`` values).  Curves of other bones or properties are ignored.
    """
    F, J = len(frames), len(names)
    index = {n: j for j, n in enumerate(names)}
    quats = np.zeros((F, J, 4))
    quats[..., 0] = 1.0
    euler = {}
    axis_angle = {}
    loc = np.zeros((F, J, 3))
    has_loc = np.zeros(J, dtype=bool)
    for fc in fcurves:
        path = fc.data_path
        if not path.startswith('pose.bones["'):
            continue
        name, _, prop = path[len('pose.bones["'):].partition('"].')
        name = name.replace('\\"', '"').replace("\\\\", "\\")
        j = index.get(name)
        if j is None:
            continue
        vals = _sample_curve(fc, frames)
        if prop == "rotation_quaternion":
            quats[:, j, fc.array_index] = vals
        elif prop == "rotation_euler":
            euler.setdefault(j, np.zeros((F, 3)))[:, fc.array_index] = vals
        elif prop == "rotation_axis_angle":
            axis_angle.setdefault(j, np.zeros((F, 4)))[:, fc.array_index] = vals
        elif prop == "location":
            loc[:, j, fc.array_index] = vals
            has_loc[j] = True
    return quats, loc, has_loc, euler, axis_angle


def _sample_curve(fc, frames: np.ndarray) -> np.ndarray:
    """F-curve ``fc``'s values at ``frames``: its keys' own values when it has a key on
    each of them (and no modifier that changes them), else ``fc.evaluate`` per frame."""
    kp = fc.keyframe_points
    n = len(kp)
    if n == 0:
        return np.zeros(len(frames))
    co = np.empty(2 * n, dtype=np.float32)
    kp.foreach_get("co", co)
    co = co.reshape(n, 2).astype(float)
    plain = all(m.type == "CYCLES" and not m.mute for m in fc.modifiers) and (
        len(frames) == 0 or (frames[0] >= co[0, 0] - 1e-4 and frames[-1] <= co[-1, 0] + 1e-4))
    if n >= len(frames) and (not fc.modifiers or plain):
        # Keyed on every frame (what PainAnim and io_anim_bvh write): read the values
        # (a Cycles modifier changes nothing inside the keyed range).
        idx = np.searchsorted(co[:, 0], frames - 1e-4)
        idx = np.minimum(idx, n - 1)
        if np.all(np.abs(co[idx, 0] - frames) < 1e-4):
            return co[idx, 1]
    return np.array([fc.evaluate(float(f)) for f in frames])
