"""An armature's bones as a core Skeleton: reading a rig's rest pose, building an armature.

A :class:`Rig` is what the rest of ``operators/`` needs to convert poses between a core
Motion (all-identity rest, see ``painanim.__init__``) and pose-bone channels: the
Skeleton in armature space and each bone's rest orientation ``B`` (from
``bone.matrix_local``).  The array work is the core's (:mod:`painanim.armature`); this
module reads and makes the Blender data.  Nothing here writes animation.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy

import numpy as np

from ..painanim import armature, roles
from ..painanim.motion import Motion, Skeleton, reorder_joints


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
    reader: object = None   # a control rig's (operators.control_rig): action -> Motion
    writer: object = None   # ... and Motion -> curves of its controls
    keyed: tuple = None     # the bones its actions key (default: the skeleton's)

    @property
    def bone_names(self):
        return self.skeleton.names

    @property
    def keyed_names(self) -> list:
        return list(self.keyed) if self.keyed is not None else self.skeleton.names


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


def rig_from_armature(ob, *, single_root=True, bones=None) -> Rig:
    """Read an armature object's rest pose into a :class:`Rig` (nothing is changed).

    ``single_root``: for an armature with several root bones, the Rig holds only the
    body's hierarchy, found by bone roles (:func:`roles.body_hierarchy`); the other
    roots' bones are not part of it, so nothing PainAnim writes touches them.  Raises
    ValueError when no root holds a body.  The importer's own multi-figure armatures
    pass False (every bone).  ``bones``: only these bone names (a set closed under
    parents, e.g. :func:`body_rig`'s), a bone that lost its children getting an End Site
    at its tail.  A rig Rigify generated is read as its deforming bones, animated
    through its FK controls (:func:`operators.control_rig.deform_rig`).
    """
    from . import control_rig

    if single_root and control_rig.is_control_rig(ob):
        return control_rig.deform_rig(ob, bones=bones)
    data = ob.data.bones
    n = len(data)
    names = [b.name for b in data]
    index = {nm: i for i, nm in enumerate(names)}
    mats = np.empty(n * 16, dtype=np.float32)
    data.foreach_get("matrix_local", mats)
    tails = np.empty(n * 3, dtype=np.float32)
    data.foreach_get("tail_local", tails)
    parents = np.array([index[b.parent.name] if b.parent else -1 for b in data], dtype=np.int64)
    mats = mats.astype(float).reshape(n, 4, 4).transpose(0, 2, 1)
    tails = tails.astype(float).reshape(n, 3)
    if bones is not None:
        sel = np.array(sorted(index[b] for b in bones), dtype=np.int64)
        remap = np.full(n, -1)
        remap[sel] = np.arange(len(sel))
        names, parents = [names[i] for i in sel], np.where(parents[sel] >= 0, remap[parents[sel]], -1)
        mats, tails = mats[sel], tails[sel]
    skel, rest_q = armature.skeleton_from_bones(names, parents, mats, tails)
    if single_root and np.count_nonzero(skel.parents < 0) > 1:
        try:
            keep = roles.body_hierarchy(skel)
        except ValueError as exc:
            raise ValueError(f"armature {ob.name!r}: {exc}") from None
        skel = roles.subtree(skel, keep[0])[1]
        rest_q = rest_q[keep]
    return Rig(skel, rest_q)


def build_armature(context, skeleton: Skeleton, name: str, *, collection=None, report=print):
    """A new armature object whose bones are ``skeleton`` at rest (Blender space).

    Heads are the rest joint positions; tails follow Blender's BVH importer (the only
    child's head, the mean of several children, the End Site, or a short stub), so the
    rig looks the same as one ``import_anim.bvh`` makes.  Returns ``(object, Rig)``.
    """
    heads, tails = armature.bone_ends(skeleton)
    J = len(skeleton)
    parents = skeleton.parents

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


def body_rig(ob, rig: Rig, motions) -> tuple:
    """``(Rig, motions)`` with only the bones that take part in ``motions`` (Motions on
    ``rig``'s skeleton, :func:`roles.moving_body`): the bake works and keys on these,
    and the rest (face and finger bones hanging at rest) are left as they are.  Returns
    the inputs themselves when every bone takes part.  Does not mutate them.
    """
    keep = roles.moving_body(rig.skeleton, motions)
    if len(keep) == len(rig.skeleton):
        return rig, list(motions)
    small = rig_from_armature(ob, bones=[rig.skeleton.names[j] for j in keep])
    order = np.array([rig.skeleton.index(nm) for nm in small.skeleton.names], dtype=np.int64)
    out = [m.replace(skeleton=small.skeleton, translations=m.translations[:, order],
                     rotations=m.rotations[:, order]) for m in motions]
    return small, out
