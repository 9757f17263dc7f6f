"""Writing keys: slotted actions, their channelbags and F-curves, written in bulk.

Writes through slotted actions (layers, keyframe strips, channelbags), never the legacy
``action.fcurves`` that 5.0 removed, and writes keys in bulk (``keyframe_points.add`` +
``foreach_set`` on 4.5, copies of a LINEAR template curve on 5.0+), so it runs unchanged
on Blender 4.5 LTS and 5.x.

A core Motion becomes pose-bone channels through each bone's rest orientation ``B``:
``basis_rotation = B^-1 q B`` and ``location = B^-1 (t - rest_offset)``, which is what
Blender's own BVH importer does, so both give the same evaluated pose.
"""

from __future__ import annotations

import bpy

import numpy as np

from ..painanim import pose
from ..painanim.motion import Motion, reorder_joints
from .rig import Rig

OWNER_KEY = "painanim_owner"   # custom property marking data PainAnim made
OWNER_VALUE = 1
LINEAR = 1                     # Keyframe.interpolation enum value (same on 4.5 and 5.x)


def ensure_channelbag(action, slot):
    """The channelbag of ``slot`` in the action's first keyframe strip (made if needed).

    Portable stand-in for 5.0's ``anim_utils.action_ensure_channelbag_for_slot``.
    """
    layer = action.layers[0] if action.layers else action.layers.new("Layer")
    strip = layer.strips[0] if layer.strips else layer.strips.new(type="KEYFRAME")
    return strip.channelbag(slot, ensure=True)


def channelbag_for(action, slot):
    for layer in action.layers:
        for strip in layer.strips:
            cb = strip.channelbag(slot)
            if cb is not None:
                return cb
    return None


def make_cyclic(action) -> None:
    """Loop ``action``: a Cycles F-modifier on every curve of every slot (as the Loop
    option of Blender's BVH importer)."""
    for slot in action.slots:
        cb = channelbag_for(action, slot)
        for fc in (cb.fcurves if cb is not None else ()):
            if not any(m.type == "CYCLES" for m in fc.modifiers):
                fc.modifiers.new("CYCLES")


def new_action(name: str, slot_name: str, *, owned=True):
    """A new empty slotted action with one OBJECT slot; returns ``(action, slot, channelbag)``."""
    action = bpy.data.actions.new(name)
    slot = action.slots.new(id_type="OBJECT", name=slot_name)
    cb = ensure_channelbag(action, slot)
    if owned:
        action[OWNER_KEY] = OWNER_VALUE
    return action, slot, cb


_TEMPLATE_PATH = "painanim_key_template"


def write_curves(channelbag, curves, frames: np.ndarray, values: np.ndarray, *, groups=None,
                 handles=True) -> None:
    """Write keys for many F-curves at once.

    ``curves`` is a list of ``(data_path, index)``, ``values`` one column per curve
    (``(K, C)`` array, or a list of C arrays ``(K,)``), ``frames (K,)`` the key times; ``groups`` an optional
    group name per curve.
    Keys are LINEAR, written with ``foreach_set`` into curves copied from a LINEAR
    template (Blender 5.0+) or made with ``keyframe_points.add`` (4.5).
    ``handles=False`` skips ``FCurve.update()`` (frames must be increasing): LINEAR keys
    evaluate without their Bezier handles, and Blender's editors recompute handles
    when a key's interpolation or position is edited.  Blender's own BVH importer
    leaves them the same way; the import uses it for speed (a third of the writing).
    """
    frames = np.asarray(frames, dtype=np.float32)
    K = len(frames)
    co = np.empty((K, 2), dtype=np.float32)
    co[:, 0] = frames
    interp = np.full(K, LINEAR, dtype=np.int32)
    if isinstance(values, np.ndarray):
        values = values.T            # one row per curve
    fcurves = channelbag.fcurves
    # Blender 5.0+ copies an F-curve with its keys: one template per array index with K
    # LINEAR keys, copied for each curve, replaces keyframe_points.add and the per-key
    # interpolation write (a quarter of the time for long clips).
    templates = {} if K and hasattr(fcurves, "new_from_fcurve") else None
    group_cache = {}
    try:
        for c, (path, index) in enumerate(curves):
            if templates is not None:
                tmpl = templates.get(index)
                if tmpl is None:
                    tmpl = templates[index] = fcurves.new(_TEMPLATE_PATH, index=index)
                    tmpl.keyframe_points.add(K)
                    tmpl.keyframe_points.foreach_set("interpolation", interp)
                fc = fcurves.new_from_fcurve(tmpl, data_path=path)
            else:
                fc = fcurves.new(path, index=index)
            if groups is not None and groups[c]:
                g = group_cache.get(groups[c])
                if g is None:
                    g = channelbag.groups.get(groups[c]) or channelbag.groups.new(groups[c])
                    group_cache[groups[c]] = g
                fc.group = g
            kp = fc.keyframe_points
            if templates is None:
                kp.add(K)
            co[:, 1] = values[c]
            kp.foreach_set("co", co.ravel())
            if templates is None:
                kp.foreach_set("interpolation", interp)
            if handles:
                fc.update()
    finally:
        for tmpl in (templates or {}).values():
            fcurves.remove(tmpl)


def _bone_path(name: str, prop: str) -> str:
    return 'pose.bones["%s"].%s' % (bpy.utils.escape_identifier(name), prop)


def pose_channels(motion: Motion, rig: Rig, *, joints=None, locations=None, rotation_mode="QUATERNION"):
    """Convert a core Motion on ``rig.skeleton`` into pose-bone curves.

    Returns ``(curves, columns, groups)`` ready for :func:`write_curves`: rotation
    curves for ``joints`` (default all) and location curves for ``locations`` (default
    the joints with position channels or whose translation moves), the values from
    :func:`painanim.pose.motion_channels`.  ``rotation_mode`` is one Blender rotation
    mode for all joints or a list of one per joint ("QUATERNION", "AXIS_ANGLE" or an
    Euler mode such as "ZXY").
    """
    skel = rig.skeleton
    modes = [rotation_mode] * len(skel) if isinstance(rotation_mode, str) else list(rotation_mode)
    loc_values, rot_values = pose.motion_channels(motion, skel, rig.rest_q, modes, joints=joints,
                                                  locations=locations)
    return pose_curves(skel.names, loc_values, rot_values, modes)


_ROTATION_PROP = {"QUATERNION": "rotation_quaternion", "AXIS_ANGLE": "rotation_axis_angle"}


def pose_curves(names, locations, rotations, modes):
    """``(curves, columns, groups)`` for :func:`write_curves` from per-joint channel values.

    ``locations``/``rotations`` are lists of ``(joint, values (F, n))`` (location xyz;
    Euler xyz, quaternion wxyz or axis-angle), ``modes`` the rotation mode per joint;
    each bone's curves go in a group named after it.
    """
    curves, cols, groups = [], [], []
    for j, vals in locations:
        path = _bone_path(names[j], "location")
        for i in range(3):
            curves.append((path, i))
            cols.append(vals[:, i])
            groups.append(names[j])
    for j, vals in rotations:
        path = _bone_path(names[j], _ROTATION_PROP.get(modes[j], "rotation_euler"))
        for i in range(vals.shape[1]):
            curves.append((path, i))
            cols.append(vals[:, i])
            groups.append(names[j])
    return curves, cols, groups


def write_motion(ob, motion: Motion, rig: Rig, *, action_name: str, frame_start: int = 1,
                 frame_times=None, rotation_mode="QUATERNION", assign=True, owned=True,
                 joints=None, locations=None, handles=True):
    """Write ``motion`` (on ``rig.skeleton``, in the rig's space) as a new slotted action.

    Keys at ``frame_start + i`` (or at ``frame_times``), one per motion frame.
    ``rotation_mode``: "KEEP" writes each bone in the rotation mode it has (for a
    user's armature: nothing about its bones changes); otherwise the mode(s) to write,
    and the pose bones' rotation modes are set to match (for armatures we built).  ``assign`` makes it the object's
    active action in a slot named after the object.  Returns ``(action, slot)``.
    """
    if motion.skeleton.names != rig.skeleton.names:
        motion = reorder_joints(motion, rig.skeleton.names)
    if not motion.skeleton.same_structure(rig.skeleton):
        raise ValueError("the motion's skeleton does not match the armature")
    if rig.writer is not None:  # a control rig: key its controls (operators.control_rig)
        curves, values, groups = rig.writer(motion, joints=joints, locations=locations)
        return write_pose_curves(ob, rig, curves, values, groups, motion.num_frames, action_name=action_name,
                                 frame_start=frame_start, frame_times=frame_times, assign=assign, owned=owned,
                                 handles=handles)
    pbs = ob.pose.bones
    keep = rotation_mode == "KEEP"
    if keep:
        rotation_mode = [pbs[n].rotation_mode for n in rig.skeleton.names]
    curves, values, groups = pose_channels(motion, rig, joints=joints, locations=locations,
                                           rotation_mode=rotation_mode)
    return write_pose_curves(ob, rig, curves, values, groups, motion.num_frames, action_name=action_name,
                             frame_start=frame_start, frame_times=frame_times,
                             rotation_mode=None if keep else rotation_mode, assign=assign, owned=owned,
                             joints=joints, handles=handles)


def write_pose_curves(ob, rig: Rig, curves, values, groups, num_frames: int, *, action_name: str,
                      frame_start: int = 1, frame_times=None, rotation_mode=None, assign=True, owned=True,
                      joints=None, handles=True):
    """Write pose curves (from :func:`pose_channels` or :func:`pose_curves`) as a new slotted action.

    Keys at ``frame_start + i`` (or at ``frame_times``).  ``rotation_mode`` (one mode or
    one per joint) is set on the pose bones written (``joints``, default all); None
    leaves the bones' modes alone.  Returns ``(action, slot)``.
    """
    action, slot, cb = new_action(action_name, ob.name, owned=owned)
    frames = (np.arange(num_frames, dtype=float) + frame_start) if frame_times is None else frame_times
    write_curves(cb, curves, frames, values, groups=groups, handles=handles)
    if rotation_mode is not None:
        pbs = ob.pose.bones
        modes = [rotation_mode] * len(rig.skeleton) if isinstance(rotation_mode, str) else rotation_mode
        for j in (range(len(rig.skeleton)) if joints is None else joints):
            pb = pbs[rig.skeleton.names[j]]
            if pb.rotation_mode != modes[j]:
                pb.rotation_mode = modes[j]
    if assign:
        ad = ob.animation_data or ob.animation_data_create()
        ad.action = action
        ad.action_slot = slot
    return action, slot
