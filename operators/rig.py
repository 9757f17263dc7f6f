"""An armature's bones as a core Skeleton: reading a rig's rest pose, building an armature.

A :class:`Rig` is what the rest of ``operators/`` needs to convert poses between a core
Motion (all-identity rest, see ``painanim.__init__``) and pose-bone channels: the
Skeleton in armature space and each bone's rest orientation ``B`` (from
``bone.matrix_local``).  Nothing here writes animation.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy

import numpy as np

from ..painanim import quat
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
