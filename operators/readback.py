"""Reading animation back: an armature's action and slot as a core Motion.

The inverse of :mod:`.keys`: ``q = B basis B^-1`` and ``t = rest_offset + B location``
per bone.  This reads the action's own data; constraints, drivers and the NLA are not
applied.
"""

from __future__ import annotations

import bpy

import numpy as np

from ..painanim import quat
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

    Defaults to the object's active action and slot.  Samples every integer frame in
    ``frame_range`` (default the action's keyed range); curves keyed once per frame
    are read directly, anything else is evaluated.  Constraints, drivers and the NLA
    are not applied: this is the action's own data.
    """
    rig = rig or rig_from_armature(ob)
    ad = ob.animation_data
    if action is None:
        if ad is None or ad.action is None:
            raise ValueError(f"{ob.name!r} has no active action")
        action = ad.action
        slot = ad.action_slot if slot is None else slot
    if slot is None:
        slot = action.slots[0] if len(action.slots) else None
    cb = channelbag_for(action, slot) if slot is not None else None
    fcurves = list(cb.fcurves) if cb is not None else []
    if frame_range is None:
        lo, hi = action.frame_range
        frame_range = (int(round(lo)), int(round(hi)))
    f0, f1 = frame_range
    frames = np.arange(f0, f1 + 1, dtype=float)
    F = len(frames)
    skel = rig.skeleton
    J = len(skel)
    index = {n: j for j, n in enumerate(skel.names)}
    quat_basis = np.zeros((F, J, 4))
    quat_basis[..., 0] = 1.0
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
            quat_basis[:, j, fc.array_index] = vals
        elif prop == "rotation_euler":
            euler.setdefault(j, np.zeros((F, 3)))[:, fc.array_index] = vals
        elif prop == "rotation_axis_angle":
            axis_angle.setdefault(j, np.zeros((F, 4)))[:, fc.array_index] = vals
        elif prop == "location":
            loc[:, j, fc.array_index] = vals
            has_loc[j] = True
    pbs = ob.pose.bones
    for j, e in euler.items():
        mode = pbs[skel.names[j]].rotation_mode
        if mode in ("QUATERNION", "AXIS_ANGLE"):
            mode = "XYZ"
        order = mode[::-1]
        quat_basis[:, j] = quat.from_euler(e[:, ["XYZ".index(a) for a in order]], order)
    for j, aa in axis_angle.items():
        quat_basis[:, j] = quat.from_axis_angle(aa[:, 1:], aa[:, 0])
    quat_basis = quat.normalize(quat_basis)
    B = rig.rest_q
    rotations = quat.sandwich(B[None], quat_basis)
    translations = np.broadcast_to(skel.offsets, (F, J, 3)).copy()
    translations[:, has_loc] += quat.rotate(B[None, has_loc], loc[:, has_loc])
    if fps is None:
        fps = scene_fps(bpy.context.scene)
    return Motion(skel, translations, quat.normalize(rotations), fps=fps, up=rig.up, unit=rig.unit,
                  forward="-Y", name=action.name)


def _sample_curve(fc, frames: np.ndarray) -> np.ndarray:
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
