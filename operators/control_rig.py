"""A generated Rigify rig as an import target: clips key its FK controls.

Rigify's generated rig deforms through its ``DEF-`` bones, which follow ``ORG-`` bones,
which follow the controls through constraints; keying the ``DEF-`` bones would be
overridden, and a rig keyed that way could not be edited with its own controls.  So a
clip is retargeted onto the ``DEF-`` skeleton (the deforming hierarchy, read by
:func:`deform_rig`) and each FK control of :data:`CONTROLS` is keyed so that the bone
it carries lands where the retarget put it (:func:`painanim.controls.pose_controls`
does the matrix work); the limbs' IK/FK switches are set and keyed to FK (1.0).  The
rig's bones, constraints and drivers are not changed.  See docs/design.md §10.
"""

from __future__ import annotations

import bpy

import numpy as np

from ..painanim import armature, controls, pose, quat
from . import keys
from .rig import Rig

_SIDES = "LR"
_LIMBS = (("shoulder", "shoulder"), ("upper_arm_fk", "upper_arm"), ("forearm_fk", "forearm"), ("hand_fk", "hand"),
          ("thigh_fk", "thigh"), ("shin_fk", "shin"), ("foot_fk", "foot"), ("toe_fk", "toe"))
CONTROLS = {
    "torso": "DEF-spine.002", "hips": None, "chest": None,
    "spine_fk": "DEF-spine", "spine_fk.001": "DEF-spine.001", "spine_fk.002": "DEF-spine.002",
    "spine_fk.003": "DEF-spine.003", "neck": "DEF-spine.004", "head": "DEF-spine.006",
    **{f"{c}.{s}": f"DEF-{d}.{s}" for s in _SIDES for c, d in _LIMBS},
}
"""Rigify's human FK controls and the deforming bone each one carries (None: kept at
rest, so the torso and the FK chain pose the spine)."""

SWITCHES = tuple(f"{b}.{s}" for b in ("upper_arm_parent", "thigh_parent") for s in _SIDES)
"""The pose bones holding each limb's ``IK_FK`` property (1.0 = FK)."""


def is_control_rig(ob) -> bool:
    """Whether ``ob`` is a rig Rigify generated with the human controls."""
    if ob is None or ob.type != "ARMATURE" or "rig_id" not in ob.data:
        return False
    bones = ob.data.bones
    return all(bones.get(n) is not None for n in list(CONTROLS) + list(SWITCHES) + ["DEF-spine"])


def _deform_parent(bone, names: set):
    """The deforming bone one step up the body from ``bone``: its nearest ancestor in
    ``names``, or the twin in ``names`` of its nearest ``ORG-`` ancestor (Rigify parents
    ``DEF-thigh.L`` to ``ORG-spine``)."""
    own = "ORG-" + bone.name[4:]
    p = bone.parent
    while p is not None:
        if p.name in names:
            return p.name
        if p.name.startswith("ORG-") and p.name != own and "DEF-" + p.name[4:] in names:
            return "DEF-" + p.name[4:]
        p = p.parent
    return None


def deform_rig(ob, bones=None) -> Rig:
    """The rig's ``DEF-`` bones below ``DEF-spine`` (or only ``bones``, a set closed
    under parents) as a :class:`Rig`, each parented to the deforming bone up the body
    from it (:func:`_deform_parent`).  Only those with an ``ORG-`` twin: the B-bone
    segments (``DEF-shin.L.001``) follow their limb bone and cannot bend on their own,
    so the skeleton's shin runs from knee to ankle.  Its reader and writer go through
    the FK controls (:func:`read_controls`, :func:`control_channels`), so the bake
    reads and keys them."""
    data = ob.data.bones
    names = {b.name for b in data if b.name.startswith("DEF-") and data.get("ORG-" + b.name[4:]) is not None}
    parent = {n: _deform_parent(data[n], names) for n in names}

    def reaches_spine(n):
        while n is not None and n != "DEF-spine":
            n = parent[n]
        return n == "DEF-spine"

    order = [b.name for b in data if b.name in names and reaches_spine(b.name)
             and (bones is None or b.name in bones)]
    index = {n: i for i, n in enumerate(order)}
    mats = np.array([np.array(data[n].matrix_local) for n in order], dtype=float)
    tails = np.array([np.array(data[n].tail_local) for n in order], dtype=float)
    parents = [index[parent[n]] if parent[n] is not None else -1 for n in order]
    skel, rest_q = armature.skeleton_from_bones(order, parents, mats, tails)
    rig = Rig(skel, rest_q, keyed=tuple(CONTROLS))
    rig.reader = lambda action, slot, frame_range, fps: read_controls(ob, rig, action, slot, frame_range, fps)
    rig.writer = lambda motion, joints=None, locations=None: control_channels(ob, motion, rig, joints=joints,
                                                                               locations=locations)
    return rig


def _constraint(ob, pb, c, influence):
    """A :class:`controls.Constraint` for Blender constraint ``c`` on ``pb``, or None for
    one that does nothing; ValueError for one :mod:`painanim.controls` cannot follow."""
    if c.mute or influence <= 0.0 or c.type == "COPY_SCALE":
        return None
    bad = ValueError(f"{ob.name!r}: bone {pb.name!r} has a {c.type} constraint PainAnim cannot follow")
    if c.type == "ARMATURE":
        if any(t.target != ob for t in c.targets):
            raise bad
        return controls.Constraint("ARMATURE", tuple((t.subtarget, t.weight) for t in c.targets), influence)
    if c.type not in controls.SUPPORTED or getattr(c, "target", None) != ob or not c.subtarget:
        raise bad
    if c.owner_space != c.target_space or c.owner_space not in ("WORLD", "LOCAL") or c.mix_mode != "REPLACE":
        raise bad
    if c.type == "COPY_ROTATION" and (not (c.use_x and c.use_y and c.use_z) or c.invert_x or c.invert_y
                                      or c.invert_z):
        raise bad
    if c.type == "COPY_TRANSFORMS" and c.head_tail != 0.0:
        raise bad
    return controls.Constraint(c.type, ((c.subtarget, 1.0),), influence, c.owner_space)


def _control_bones(ob) -> tuple:
    """``(ControlBone list, name -> index)``: the controls, their parents and the
    constraints' targets, recursively, as evaluated now (drivers applied)."""
    ev = ob.evaluated_get(bpy.context.evaluated_depsgraph_get())
    data, pbs = ob.data.bones, ob.pose.bones
    found, todo, raw = [], list(CONTROLS), {}
    while todo:
        n = todo.pop()
        if n in raw:
            continue
        b, pb = data[n], pbs[n]
        cons = [_constraint(ob, pb, c, ev.pose.bones[n].constraints[k].influence)
                for k, c in enumerate(pb.constraints)]
        cons = [c for c in cons if c is not None]
        raw[n] = (b.parent.name if b.parent else None, np.array(b.matrix_local, dtype=float), cons)
        found.append(n)
        todo += ([b.parent.name] if b.parent else []) + [t for c in cons for t, _ in c.targets]
    index = {n: i for i, n in enumerate(found)}
    out = []
    for n in found:
        par, rest, cons = raw[n]
        cons = tuple(controls.Constraint(c.kind, tuple((index[t], w) for t, w in c.targets), c.influence, c.space)
                     for c in cons)
        out.append(controls.ControlBone(n, index[par] if par is not None else -1, rest, cons))
    return out, index


def control_bases(ob, motion, rig: Rig) -> dict:
    """control name -> pose basis ``(F, 4, 4)`` that carries its :data:`CONTROLS` bone to
    ``motion`` (a Motion on ``rig.skeleton``, armature space); None controls get the
    identity.  Raises ValueError for a rig whose mechanism cannot be followed."""
    pos, rot = motion.forward_kinematics()
    skel = rig.skeleton
    world = controls.bone_matrices(pos, rot, rig.rest_q)
    bones, index = _control_bones(ob)
    rest = {n: np.array(ob.data.bones[n].matrix_local, dtype=float) for n in CONTROLS}
    desired = {}
    for ctrl, driven in CONTROLS.items():
        if driven is not None:
            j = skel.index(driven)
            desired[index[ctrl]] = controls.follow(world[:, j], np.array(ob.data.bones[driven].matrix_local),
                                                   rest[ctrl])
    bases, _ = controls.pose_controls(bones, desired, motion.num_frames)
    eye = np.broadcast_to(np.eye(4), (motion.num_frames, 4, 4))
    return {ctrl: (bases[index[ctrl]] if CONTROLS[ctrl] is not None else eye) for ctrl in CONTROLS}


def control_channels(ob, motion, rig: Rig, *, joints=None, locations=None) -> tuple:
    """``(curves, columns, groups)`` for :func:`keys.write_curves`: each control's
    rotation in its own rotation mode, the location of every control not connected to
    its parent (the torso carries the root motion; the others' stay near 0 but are
    keyed, so no value from another clip lingers), and every limb's ``IK_FK`` at 1.0.  ``joints`` (indices into
    ``rig.skeleton``): only the controls carrying those bones, no switches (the hand
    layer of a bake); ``locations == []``: no location curves."""
    bases = control_bases(ob, motion, rig)
    names = list(CONTROLS)
    pbs = ob.pose.bones
    modes = [pbs[n].rotation_mode for n in names]
    wanted = None if joints is None else {rig.skeleton.names[j] for j in joints}
    locs, rotations = [], []
    for k, n in enumerate(names):
        if wanted is not None and CONTROLS[n] not in wanted:
            continue
        B = bases[n]
        loc = B[:, :3, 3]
        if locations != [] and not ob.data.bones[n].use_connect:  # always: no stale location from another clip
            locs.append((k, np.array(loc)))
        q = pose.continuous_quat(quat.from_matrix(B[:, :3, :3]))
        if modes[k] == "QUATERNION":
            rotations.append((k, q))
        elif modes[k] == "AXIS_ANGLE":
            raise ValueError(f"control {n!r} uses axis-angle rotation; PainAnim keys quaternion or Euler controls")
        else:
            rotations.append((k, pose.euler_from_quat(q[:, 0], q[:, 1], q[:, 2], q[:, 3], modes[k])))
    curves, cols, groups = keys.pose_curves(names, locs, rotations, modes)
    for n in (SWITCHES if wanted is None else ()):
        curves.append(('pose.bones["%s"]["IK_FK"]' % bpy.utils.escape_identifier(n), 0))
        cols.append(np.ones(motion.num_frames))
        groups.append(n)
    return curves, cols, groups


def read_controls(ob, rig: Rig, action, slot, frame_range=None, fps=None):
    """The Motion on ``rig.skeleton`` that ``action``'s keys on the FK controls give
    (the inverse of :func:`control_channels`): the controls' bases through the rig's
    mechanism (:func:`painanim.controls.pose_controls`), each :data:`CONTROLS` bone
    carried by its control and every other deforming bone rigidly by its parent."""
    from ..painanim.motion import Motion, Skeleton
    from . import readback, scene

    cb = keys.channelbag_for(action, slot) if slot is not None else None
    if frame_range is None:
        lo, hi = action.frame_range
        frame_range = (int(round(lo)), int(round(hi)))
    frames = np.arange(frame_range[0], frame_range[1] + 1, dtype=float)
    names = list(CONTROLS)
    quats, loc, has_loc, euler, axis_angle = readback._bone_channels(list(cb.fcurves) if cb is not None else [],
                                                                     names, frames)
    eulers = {j: (e, ob.pose.bones[names[j]].rotation_mode) for j, e in euler.items()}
    flat = Skeleton(names, np.full(len(names), -1), np.zeros((len(names), 3)))
    t, q = pose.motion_from_channels(flat, quat.identity((len(names),)), quats, loc, has_loc, eulers, axis_angle)
    F = len(frames)
    basis = np.zeros((F, len(names), 4, 4))
    basis[..., :3, :3] = quat.to_matrix(q)
    basis[..., :3, 3] = t
    basis[..., 3, 3] = 1.0
    bones, index = _control_bones(ob)
    _, worlds = controls.pose_controls(bones, {}, F, given={index[n]: basis[:, k] for k, n in enumerate(names)})
    carrier = {d: c for c, d in CONTROLS.items() if d is not None}
    skel, data = rig.skeleton, ob.data.bones
    rest = np.array([np.array(data[n].matrix_local, dtype=float) for n in skel.names])
    W = np.empty((F, len(skel), 4, 4))
    for j, n in enumerate(skel.names):
        if n in carrier:
            c = carrier[n]
            W[:, j] = controls.follow(worlds[index[c]], np.array(data[c].matrix_local, dtype=float), rest[j])
        elif skel.parents[j] >= 0:
            W[:, j] = controls.follow(W[:, skel.parents[j]], rest[skel.parents[j]], rest[j])
        else:
            W[:, j] = rest[j]
    rotations, root = controls.local_motion(W, rig.rest_q, skel.parents)
    translations = np.broadcast_to(skel.offsets, (F,) + skel.offsets.shape).copy()
    translations[:, 0] = root
    return Motion(skel, translations, rotations, fps=fps or scene.scene_fps(bpy.context.scene), up=rig.up,
                  unit=rig.unit, forward="-Y", name=action.name)


def straight_neck(motion):
    """``motion`` (on the DEF- skeleton) with the neck as Rigify shapes it: straight from
    ``DEF-spine.004`` to the head, ``DEF-spine.005`` on that line
    (:func:`painanim.controls.straighten`)."""
    names = motion.skeleton.names
    chain = ("DEF-spine.004", "DEF-spine.005", "DEF-spine.006")
    if not all(n in names for n in chain):
        return motion
    a, b, c = (names.index(n) for n in chain)
    if motion.skeleton.parents[b] != a or motion.skeleton.parents[c] != b:
        return motion
    return controls.straighten(motion, a, b, c)


def set_fk(ob) -> None:
    """Every limb's IK/FK switch to FK (1.0), as the keys say."""
    for n in SWITCHES:
        ob.pose.bones[n]["IK_FK"] = 1.0


def load_onto(context, ob, motion, name, filepath, *, frame_start, action_name, fps_mode, roles, target_roles,
              update_scene_range, cyclic, source_fps, report):
    """Import ``motion`` (Blender space) onto the generated rig ``ob`` as a new action
    keying its FK controls (see the module docstring); the worker behind
    ``bvh_import._load_onto`` for such rigs.  Returns ``(ob, action)``."""
    from . import bvh_import, nla

    rig = deform_rig(ob)
    on_rig, src_map, _ = bvh_import.retarget_onto(motion, rig, roles, target_roles)
    report({"INFO"}, f"Bone roles: {name} matched the {src_map.rig} map; {ob.name} is a generated Rigify rig: "
                     f"keying its FK controls")
    on_rig = straight_neck(on_rig)
    curves, values, groups = control_channels(ob, on_rig, rig)
    bvh_import.check_keys(name, curves, values)
    state = bvh_import.SceneState(context)
    action = None
    try:
        action, slot = keys.write_pose_curves(ob, rig, curves, values, groups, on_rig.num_frames,
                                               action_name=action_name or name, frame_start=frame_start,
                                               assign=False, owned=False, handles=False)
        set_fk(ob)
        bvh_import._finish(context.scene, action, filepath, frame_start, on_rig.num_frames, fps_mode, motion.fps,
                           cyclic, update_scene_range, source_fps)
        kept = nla.keep_action(ob, action, slot)
    except Exception:
        state.restore(context, [(None, None, action)])
        raise
    report({"INFO"}, f"Imported {name} onto {ob.name}: {on_rig.num_frames} frames as action {action.name}, "
                     f"{kept} ({len(CONTROLS)} FK controls, limbs switched to FK)")
    bvh_import._warn_rate(action, context.scene, report)
    return ob, action
