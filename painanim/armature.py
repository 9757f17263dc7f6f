"""A Skeleton as an armature's bones, both ways, in arrays (no Blender data here).

Reading: an armature's bones (names, parents, armature-space rest matrices, tails)
become a core Skeleton with an all-identity rest (see ``painanim.__init__``) plus each
bone's rest orientation ``B``, which the Blender boundary needs to convert poses
(``basis = B^-1 q B``, see :mod:`painanim.pose`).  Building: the head and tail of each
bone of an armature made from a Skeleton, placed as Blender's own BVH importer places
them, so the rig looks the same as one ``import_anim.bvh`` makes.

Nothing here mutates its inputs.
"""

from __future__ import annotations

import numpy as np

from . import quat
from .motion import Skeleton


def topological_order(parents) -> np.ndarray:
    """Joint indices ordered by depth in the hierarchy (roots first, stable otherwise).

    ``parents (J,)``: parent index per joint, -1 for a root, in any order.  Taking the
    joints in the returned order puts every parent before its children.
    """
    parents = np.asarray(parents, dtype=np.int64)
    depth = np.zeros(len(parents), dtype=np.int64)
    for i in range(len(parents)):
        j, d = i, 0
        while parents[j] >= 0:
            j = parents[j]
            d += 1
        depth[i] = d
    return np.argsort(depth, kind="stable")


def skeleton_from_bones(names, parents, matrices, tails) -> tuple:
    """A Skeleton and rest orientations from an armature's bones at rest.

    ``names (J,)`` bone names, ``parents (J,)`` parent index per bone (-1 for a root),
    ``matrices (J, 4, 4)`` the bones' armature-space rest matrices (column vectors:
    the head is ``matrices[j, :3, 3]``), ``tails (J, 3)`` the bones' armature-space
    tails, all in the armature's bone order.  When a child comes before its parent the
    bones are put in depth order (parents first).  Offsets are head minus parent head
    (the root's: its head), a bone without children has an End Site at its tail;
    every joint gets "YXZ" rotation channels and roots get position channels.
    Returns ``(skeleton, rest_q (J, 4))`` in the skeleton's joint order.
    """
    names = list(names)
    n = len(names)
    parents = np.asarray(parents, dtype=np.int64)
    mats = np.asarray(matrices, dtype=float)
    tails = np.asarray(tails, dtype=float)
    if np.any(parents[1:] >= np.arange(1, n)) or (n and parents[0] != -1):
        order = topological_order(parents)
        names = [names[i] for i in order]
        mats = mats[order]
        tails = tails[order]
        remap = np.empty(n, dtype=np.int64)
        remap[order] = np.arange(n)
        parents = np.array([remap[parents[i]] if parents[i] >= 0 else -1 for i in order], dtype=np.int64)
    heads = mats[:, :3, 3]
    offsets = heads.copy()
    child = parents >= 0
    offsets[child] = heads[child] - heads[parents[child]]
    end_sites = np.full((n, 3), np.nan)
    has_child = np.zeros(n, dtype=bool)
    has_child[parents[parents >= 0]] = True
    end_sites[~has_child] = tails[~has_child] - heads[~has_child]
    skel = Skeleton(names, parents, offsets, end_sites, ["YXZ"] * n, parents < 0)
    return skel, quat.from_matrix(mats[:, :3, :3])


def bone_ends(skeleton: Skeleton) -> tuple:
    """Heads and tails ``(J, 3)`` for an armature built from ``skeleton`` at rest.

    Heads are the rest joint positions.  A tail is the End Site, else the only child's
    head, else the mean of the children's heads; a bone left (nearly) zero-length, like
    CMU's hip connectors or a leaf with no End Site, gets a stub along +Z a quarter of
    the average bone long, so it is visible and has a frame (as Blender's BVH importer
    does).  Returns ``(heads, tails)``.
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
            tails[j] = heads[j] + np.array([0.0, 0.0, 0.25 * avg])
    return heads, tails
