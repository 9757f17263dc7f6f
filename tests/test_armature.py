"""painanim.armature: an armature's bones as a Skeleton and back, in arrays.

Rest data read from bones (heads, rest orientations, tails) in any bone order gives
the Skeleton the bones describe; the heads and tails an armature built from a
Skeleton gets follow Blender's BVH importer's rules, checked on a hand-made hierarchy
with every case and on a real clip.
"""

from __future__ import annotations

import numpy as np
from clips import SAMPLES

from painanim import armature, bvh, quat, space
from painanim.motion import Skeleton


def _bones_of(skel, rest_q, tails, order):
    """What an armature lists for ``skel``'s joints, in bone order ``order``."""
    heads = skel.rest_positions()
    mats = np.tile(np.eye(4), (len(skel), 1, 1))
    mats[:, :3, :3] = quat.to_matrix(rest_q)
    mats[:, :3, 3] = heads
    pos = {j: k for k, j in enumerate(order)}
    parents = [pos[skel.parents[j]] if skel.parents[j] >= 0 else -1 for j in order]
    return [skel.names[j] for j in order], parents, mats[order], tails[order]


def _walk():
    return space.to_blender(bvh.read(SAMPLES / "walk_cmu_131_01.bvh")).skeleton


def test_topological_order_puts_parents_first_and_keeps_siblings_in_order():
    parents = np.array([2, 2, -1, 0, 0, 1, -1])
    order = armature.topological_order(parents)
    assert list(order) == [2, 6, 0, 1, 3, 4, 5]
    assert np.array_equal(parents, [2, 2, -1, 0, 0, 1, -1])        # not mutated
    seen = set()
    for j in order:
        assert parents[j] < 0 or parents[j] in seen
        seen.add(j)


def test_bones_in_any_order_read_as_the_skeleton_they_describe():
    """The walk's skeleton in Blender space, with random rest orientations, listed
    children first: the Skeleton read back has parents first, the same offsets, End
    Sites at the leaves' tails, and each joint's rest orientation."""
    skel = _walk()
    J = len(skel)
    rng = np.random.default_rng(0)
    rest_q = quat.normalize(rng.normal(size=(J, 4)))
    heads = skel.rest_positions()
    tails = heads + rng.normal(0.0, 0.05, (J, 3))
    order = np.arange(J)[::-1]
    names, parents, mats, bone_tails = _bones_of(skel, rest_q, tails, order)
    inputs = [np.array(a, copy=True) for a in (parents, mats, bone_tails)]
    got, got_q = armature.skeleton_from_bones(names, parents, mats, bone_tails)
    for a, b in zip(inputs, (parents, mats, bone_tails)):
        assert np.array_equal(a, b)
    assert got.parents[0] == -1 and all(got.parents[j] < j for j in range(1, J))
    idx = [got.names.index(n) for n in skel.names]
    assert np.array_equal(got.parents[idx], [idx[p] if p >= 0 else -1 for p in skel.parents])
    assert np.abs(got.offsets[idx] - skel.offsets).max() < 1e-12
    assert np.abs(got.rest_positions()[idx] - heads).max() < 1e-12
    assert np.abs(quat.dot(got_q[idx], rest_q)).min() > 1 - 1e-12
    leaves = np.array([not skel.children(j) for j in range(J)])
    assert np.isnan(got.end_sites[idx][~leaves]).all()
    assert np.abs(got.end_sites[idx][leaves] - (tails - heads)[leaves]).max() < 1e-12
    assert list(got.position_channels) == [p < 0 for p in got.parents]
    assert got.rot_orders == ["YXZ"] * J


def test_bones_in_depth_order_keep_their_order():
    skel = _walk()
    J = len(skel)
    rest_q = np.tile([1.0, 0.0, 0.0, 0.0], (J, 1))
    names, parents, mats, tails = _bones_of(skel, rest_q, skel.rest_positions() + [0.0, 0.0, 0.1], np.arange(J))
    got, _ = armature.skeleton_from_bones(names, parents, mats, tails)
    assert got.names == skel.names and np.array_equal(got.parents, skel.parents)


def test_bone_ends_follow_blenders_importer():
    """Root with two children (tail at their mean), a chain (tail at the only child),
    a leaf with an End Site (tail there), a zero-length connector and a leaf without
    an End Site (both a +Z stub a quarter of the average real bone long)."""
    names = ["root", "a", "a_end", "b", "b_hip", "b_leg"]
    parents = [-1, 0, 1, 0, 3, 4]
    offsets = [[1.0, 2.0, 3.0], [1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [-1.0, 0.0, 1.0], [0.0, 0.0, 0.0],
               [0.0, -3.0, 0.0]]
    end_sites = np.full((6, 3), np.nan)
    end_sites[2] = [0.0, 0.5, 0.0]
    skel = Skeleton(names, parents, offsets, end_sites)
    before = skel.copy()
    heads, tails = armature.bone_ends(skel)
    assert np.array_equal(skel.offsets, before.offsets)
    assert np.array_equal(skel.end_sites, before.end_sites, equal_nan=True)
    assert np.array_equal(heads, skel.rest_positions())
    avg = (0.5 + 2.0 + 0.5 + 3.0) / 4          # root, a, a_end, b_hip: the bones with length
    expected = [[1.0, 2.0, 3.5],                # mean of a (2, 2, 3) and b (0, 2, 4)
                [2.0, 4.0, 3.0],                # a_end's head
                [2.0, 4.5, 3.0],                # its End Site
                [0.0, 2.0, 4.0 + 0.25 * avg],   # b's only child sits on its head: a stub
                [0.0, -1.0, 4.0],               # b_leg's head
                [0.0, -1.0, 4.0 + 0.25 * avg]]  # a leaf without an End Site: a stub
    assert np.abs(tails - expected).max() < 1e-12


def test_a_real_clip_gets_bones_with_length():
    skel = _walk()
    heads, tails = armature.bone_ends(skel)
    length = np.linalg.norm(tails - heads, axis=-1)
    assert (length > 1e-6).all()
    single = [j for j in range(len(skel)) if len(skel.children(j)) == 1 and np.isnan(skel.end_sites[j]).any()]
    for j in single:
        (c,) = skel.children(j)
        if np.linalg.norm(heads[c] - heads[j]) > 1e-3:
            assert np.array_equal(tails[j], heads[c])
