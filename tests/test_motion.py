"""Motion helpers: partial FK, concatenation, joint reordering (numpy only)."""

import numpy as np
import pytest
from clips import read_clip

from painanim.motion import concat, forward_kinematics, partial_forward_kinematics, reorder_joints


@pytest.fixture(scope="module")
def walk():
    return read_clip("cmu/cmu_131_01_start_walk_stop.bvh").frames(0, 200)


def test_partial_fk_equals_full_fk_on_the_chains_it_was_asked_for(walk):
    sk = walk.skeleton
    hand, head = sk.index("RightWrist"), sk.index("Head")
    full = forward_kinematics(sk.parents, walk.translations, walk.rotations)
    part = partial_forward_kinematics(sk.parents, walk.translations, walk.rotations, [hand, head])
    asked = sorted(set(sk.chain(hand)) | set(sk.chain(head)))
    for a, b in zip(full, part):
        assert np.array_equal(a[:, asked], b[:, asked])
        others = [j for j in range(len(sk)) if j not in asked]
        assert np.isnan(b[:, others]).all()


def test_concat_and_reorder(walk):
    both = concat([walk.frames(0, 50), walk.frames(0, 0), walk.frames(50)], name="joined")
    assert both.name == "joined" and np.array_equal(both.rotations, walk.rotations)
    names = walk.skeleton.names
    # Any order with parents first: here the legs after the spine and arms.
    order = [names[0]] + [n for n in names[1:] if "Hip" not in n and "Knee" not in n and "Ankle" not in n
                          and "Toe" not in n] + [n for n in names[1:] if any(k in n for k in
                                                                              ("Hip", "Knee", "Ankle", "Toe"))]
    moved = reorder_joints(walk, order)
    assert moved.skeleton.names == order
    pa, pb = walk.world_positions(), moved.world_positions()
    assert np.allclose(pa[:, [names.index(n) for n in order]], pb, atol=1e-9)
    with pytest.raises(ValueError):
        concat([walk.frames(0, 0)])
