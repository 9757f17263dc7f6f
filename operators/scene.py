"""The scene boundary: the one module that turns core arrays into Blender data and back.

Everything that touches armature rest data, actions, slots, channelbags, F-curves or
NLA tracks lives here; operators and the batch command call these functions with
numpy arrays and ``painanim`` Motions.  It writes through slotted actions (layers,
keyframe strips, channelbags), never the legacy ``action.fcurves`` that 5.0 removed,
and it writes keys in bulk (``keyframe_points.add`` + ``foreach_set``), so it runs
unchanged on Blender 4.5 LTS and 5.x.

Conversion between a core Motion (all-identity rest, see ``painanim.__init__``) and a
pose bone's channels uses each bone's rest matrix ``B`` (``bone.matrix_local``):
``basis_rotation = B^-1 q B`` and ``location = B^-1 (t - rest_offset)``, which is what
Blender's own BVH importer does, so both give the same evaluated pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy

import numpy as np

from ..painanim import pose, quat
from ..painanim.motion import Motion, Skeleton, reorder_joints

OWNER_KEY = "painanim_owner"   # custom property marking data PainAnim made
OWNER_VALUE = 1
LINEAR = 1                     # Keyframe.interpolation enum value (same on 4.5 and 5.x)


# ------------------------------------------------------------------------------------
# Rest data
# ------------------------------------------------------------------------------------

@dataclass
class Rig:
    """An armature seen as a core Skeleton plus what the boundary needs to convert poses.

    ``skeleton``  the armature's bones as a Skeleton (armature space, all-identity rest)
    ``bone_names`` bone names in skeleton order (== skeleton.names)
    ``rest_q``    bone rest orientations ``(J, 4)`` (from ``matrix_local``), armature space
    ``up``, ``unit`` the rig's space ("Z", "m" for anything built in Blender)
    """

    skeleton: Skeleton
    rest_q: np.ndarray
    up: str = "Z"
    unit: str = "m"

    @property
    def bone_names(self):
        return self.skeleton.names


MAX_NAME_BYTES = 63  # Blender's limit on ID and bone names (UTF-8 bytes)


def _clip_utf8(text: str, limit: int) -> str:
    data = text.encode("utf-8")
    return text if len(data) <= limit else data[:limit].decode("utf-8", "ignore")


def blender_names(names) -> list:
    """``names`` as Blender can hold them as bones: clipped to 63 UTF-8 bytes, and made
    unique the way Blender does (a clipped base with ".001", ".002", ...)."""
    out, used = [], set()
    for name in names:
        new = _clip_utf8(name, MAX_NAME_BYTES)
        k = 0
        while new in used:
            k += 1
            suffix = ".%03d" % k
            new = _clip_utf8(name, MAX_NAME_BYTES - len(suffix)) + suffix
        used.add(new)
        out.append(new)
    return out


def rig_from_armature(ob, *, single_root=True) -> Rig:
    """Read an armature object's rest pose into a :class:`Rig` (nothing is changed).

    ``single_root``: raise ValueError for an armature with several root bones (what
    PainAnim's bakes and retargeting need); the importer's own multi-figure armatures
    pass False.
    """
    bones = ob.data.bones
    n = len(bones)
    names = [b.name for b in bones]
    index = {nm: i for i, nm in enumerate(names)}
    mats = np.empty(n * 16, dtype=np.float32)
    bones.foreach_get("matrix_local", mats)
    mats = mats.astype(float).reshape(n, 4, 4).transpose(0, 2, 1)
    # Parents before children: Blender lists bones depth-first from the roots, but do
    # not rely on it; order by depth when needed.
    parents = np.array([index[b.parent.name] if b.parent else -1 for b in bones], dtype=np.int64)
    if np.any(parents[1:] >= np.arange(1, n)) or (n and parents[0] != -1):
        order = _topological(parents)
        names = [names[i] for i in order]
        mats = mats[order]
        remap = np.empty(n, dtype=np.int64)
        remap[order] = np.arange(n)
        parents = np.array([remap[parents[i]] if parents[i] >= 0 else -1 for i in order], dtype=np.int64)
    roots = np.nonzero(parents < 0)[0]
    if len(roots) > 1 and single_root:
        raise ValueError(f"armature {ob.name!r} has {len(roots)} root bones; PainAnim needs one root")
    heads = mats[:, :3, 3]
    offsets = heads.copy()
    child = parents >= 0
    offsets[child] = heads[child] - heads[parents[child]]
    tails = np.array([bones[nm].tail_local for nm in names], dtype=float)
    end_sites = np.full((n, 3), np.nan)
    has_child = np.zeros(n, dtype=bool)
    has_child[parents[parents >= 0]] = True
    end_sites[~has_child] = tails[~has_child] - heads[~has_child]
    skel = Skeleton(names, parents, offsets, end_sites, ["YXZ"] * n, parents < 0)
    rest_q = quat.from_matrix(mats[:, :3, :3])
    return Rig(skel, rest_q)


def _topological(parents: np.ndarray) -> np.ndarray:
    depth = np.zeros(len(parents), dtype=np.int64)
    for i in range(len(parents)):
        j, d = i, 0
        while parents[j] >= 0:
            j = parents[j]
            d += 1
        depth[i] = d
    return np.argsort(depth, kind="stable")


def build_armature(context, skeleton: Skeleton, name: str, *, collection=None, report=print):
    """A new armature object whose bones are ``skeleton`` at rest (Blender space).

    Heads are the rest joint positions; tails follow Blender's BVH importer (the only
    child's head, the mean of several children, the End Site, or a short stub), so the
    rig looks the same as one ``import_anim.bvh`` makes.  Returns ``(object, Rig)``.
    """
    heads = skeleton.rest_positions()
    J = len(skeleton)
    parents = skeleton.parents
    tails = np.empty_like(heads)
    children = [[] for _ in range(J)]
    for j in range(1, J):
        if parents[j] >= 0:
            children[parents[j]].append(j)
    lengths = []
    for j in range(J):
        if not np.isnan(skeleton.end_sites[j]).any():
            tails[j] = heads[j] + skeleton.end_sites[j]
        elif len(children[j]) == 1:
            tails[j] = heads[children[j][0]]
        elif children[j]:
            tails[j] = heads[children[j]].mean(axis=0)
        else:
            tails[j] = heads[j]
        length = np.linalg.norm(tails[j] - heads[j])
        if length > 1e-9:
            lengths.append(length)
    avg = float(np.mean(lengths)) if lengths else 0.1
    for j in range(J):
        if np.linalg.norm(tails[j] - heads[j]) < 0.001 * max(avg, 1e-9) or np.linalg.norm(tails[j] - heads[j]) < 1e-6:
            # Zero-length bones (CMU's hip connectors) get a stub along +Z, a short
            # fraction of the average bone, so they are visible and have a frame.
            tails[j] = heads[j] + np.array([0.0, 0.0, 0.25 * avg])

    arm = bpy.data.armatures.new(name)
    ob = bpy.data.objects.new(name, arm)
    (collection or context.collection).objects.link(ob)
    view_layer = context.view_layer
    prev_active = view_layer.objects.active
    prev_mode = context.mode
    for o in context.selected_objects:
        o.select_set(False)
    ob.select_set(True)
    view_layer.objects.active = ob
    try:
        if prev_mode != "OBJECT" and prev_active is not None:
            bpy.ops.object.mode_set(mode="OBJECT")
        bpy.ops.object.mode_set(mode="EDIT")
        ebs = arm.edit_bones
        made = []
        for j in range(J):
            eb = ebs.new(skeleton.names[j])
            eb.head = heads[j]
            eb.tail = tails[j]
            eb.roll = 0.0
            made.append(eb)
        for j in range(1, J):
            if parents[j] < 0:
                continue  # another figure's root
            eb = made[j]
            eb.parent = made[parents[j]]
            if (not skeleton.position_channels[j]) and np.allclose(tails[parents[j]], heads[j], atol=1e-9):
                eb.use_connect = True
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    rig = rig_from_armature(ob, single_root=False)
    if sorted(rig.skeleton.names) != sorted(skeleton.names):
        raise ValueError("bone names changed when building the armature (names longer than 63 bytes?)")
    # Blender lists bones depth first; keep the source's channel facts in that order.
    rig.skeleton = reorder_joints(Motion(skeleton, np.zeros((1, J, 3)) + skeleton.offsets,
                                         np.tile([1.0, 0.0, 0.0, 0.0], (1, J, 1)), fps=1.0),
                                  rig.skeleton.names).skeleton
    return ob, rig


# ------------------------------------------------------------------------------------
# Actions, slots, channelbags, curves
# ------------------------------------------------------------------------------------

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


def scene_fps(scene_data) -> float:
    """The scene's frame rate in frames per second (``fps / fps_base``)."""
    return scene_data.render.fps / scene_data.render.fps_base


def set_scene_fps(scene_data, fps: float) -> None:
    """Set ``scene.render.fps``/``fps_base`` to ``fps`` (integer rate where it is one)."""
    r = scene_data.render
    rounded = round(fps)
    if abs(fps - rounded) < 1e-3 * fps:
        r.fps, r.fps_base = int(rounded), 1.0
    else:
        base = max(1, int(round(fps))) / fps
        r.fps, r.fps_base = max(1, int(round(fps))), base


def make_cyclic(action) -> None:
    """Loop ``action``: a Cycles F-modifier on every curve of every slot (as the Loop
    option of Blender's BVH importer)."""
    for slot in action.slots:
        cb = channelbag_for(action, slot)
        for fc in (cb.fcurves if cb is not None else ()):
            if not any(m.type == "CYCLES" for m in fc.modifiers):
                fc.modifiers.new("CYCLES")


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
    """Convert a core Motion on ``rig.skeleton`` into pose-bone channel arrays.

    Returns ``(curves, columns, groups)`` ready for :func:`write_curves`: quaternion
    (or Euler, see ``rotation_mode``) curves for ``joints`` (default all) and location
    curves for ``locations`` (default the joints with position channels or whose
    translation moves).
    ``rotation_mode`` is one Blender rotation mode for all joints or a list of one
    per joint ("QUATERNION", "AXIS_ANGLE" or an Euler mode such as "ZXY").
    """
    skel = rig.skeleton
    J = len(skel)
    joints = range(J) if joints is None else joints
    if locations is None:
        # Joints with position channels, and any whose translation leaves its rest
        # offset (e.g. Bandai's Hips below a still joint_Root, on a rig from Blender).
        moved = np.abs(motion.translations - skel.offsets[None]).max(axis=(0, 2)) > 1e-9
        locations = [j for j in range(J) if skel.position_channels[j] or moved[j]]
    joints = list(joints)
    B = rig.rest_q
    Binv = quat.conjugate(B)
    # Only the joints written: a layer of two arm bones converts two bones.
    basis = quat.sandwich(Binv[None, joints], motion.rotations[:, joints])
    loc_values = [(j, quat.rotate(Binv[j], motion.translations[:, j] - skel.offsets[j])) for j in locations]
    modes = [rotation_mode] * J if isinstance(rotation_mode, str) else list(rotation_mode)
    values_of = {}
    for mode in dict.fromkeys(modes[j] for j in joints):
        ks = [k for k, j in enumerate(joints) if modes[j] == mode]
        q = basis[:, ks]
        if mode == "QUATERNION":
            # Continuous tracks (no sign flips between frames), so interpolating
            # between keys never takes the long way round.
            vals = _continuous(q)
        elif mode == "AXIS_ANGLE":
            ang = quat.angle(q)
            axis = q[..., 1:] * np.sign(q[..., :1])
            n = np.linalg.norm(axis, axis=-1, keepdims=True)
            axis = np.where(n > 1e-12, axis / np.maximum(n, 1e-12), [0.0, 1.0, 0.0])
            vals = np.concatenate((ang[..., None], axis), axis=-1)
        else:
            vals = euler_xyz(q, mode)
        for col, k in enumerate(ks):
            values_of[k] = vals[:, col]
    return pose_curves(skel.names, loc_values, [(j, values_of[k]) for k, j in enumerate(joints)], modes)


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


def _continuous(q: np.ndarray) -> np.ndarray:
    """Flip quaternion signs along frames so consecutive keys are on the same hemisphere."""
    return pose.continuous_quat(np.array(q, dtype=float))


def euler_xyz(q: np.ndarray, mode: str) -> np.ndarray:
    """Blender ``rotation_euler`` values ``(F, ..., 3)`` for rotation mode ``mode``, continuous.

    Blender's mode "ABC" applies A first, i.e. ``R = R_C R_B R_A``.  Of the two Euler
    solutions each frame takes the one nearer the previous frame (as Blender's
    ``to_euler(mode, compat)`` does) and angles are unwrapped, so keys interpolate
    without flips (:func:`painanim.pose.euler_from_quat`, in float64).
    """
    q = np.asarray(q, dtype=float)
    return pose.euler_from_quat(q[..., 0], q[..., 1], q[..., 2], q[..., 3], mode)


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


# ------------------------------------------------------------------------------------
# Reading animation back
# ------------------------------------------------------------------------------------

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


# ------------------------------------------------------------------------------------
# Evaluated poses (for checks and tests)
# ------------------------------------------------------------------------------------

def evaluated_heads(context, ob, frames) -> np.ndarray:
    """World positions ``(F, J, 3)`` of the bone heads as Blender evaluates them.

    Goes through the depsgraph frame by frame (``scene.frame_set``), so the NLA,
    constraints and drivers all apply.  Bone order is the armature's.
    """
    scene = context.scene
    frame_orig = scene.frame_current
    pbs = ob.pose.bones
    n = len(pbs)
    out = np.empty((len(frames), n, 3))
    buf = np.empty(n * 3, dtype=np.float32)
    try:
        for i, f in enumerate(frames):
            scene.frame_set(int(f))
            pbs.foreach_get("head", buf)
            mw = np.array(ob.matrix_world)
            h = buf.reshape(n, 3).astype(float)
            out[i] = h @ mw[:3, :3].T + mw[:3, 3]
    finally:
        scene.frame_set(frame_orig)
    return out
