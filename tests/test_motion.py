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


def test_fk_joint_by_joint_and_in_floats_equals_level_by_level_to_the_bit():
    m = read_clip("cmu/cmu_131_01_start_walk_stop.bvh")
    assert m.num_frames >= 4 * 128
    sk = m.skeleton
    long_pos, long_rot = forward_kinematics(sk.parents, m.translations, m.rotations)   # joint by joint
    # The same frames in pieces of fewer than 128 frames: level by level.
    pieces = [forward_kinematics(sk.parents, m.translations[a:a + 100], m.rotations[a:a + 100])
              for a in range(0, m.num_frames, 100)]
    assert np.array_equal(long_pos, np.concatenate([p for p, _ in pieces]))
    assert np.array_equal(long_rot, np.concatenate([r for _, r in pieces]))
    assert long_pos.flags.c_contiguous and long_rot.flags.c_contiguous
    # A few frames (Python floats) equal the same frames among more (level by level).
    for few in (1, 2, 8):
        idx = np.arange(few) * 97 % m.num_frames
        some = forward_kinematics(sk.parents, m.translations[idx], m.rotations[idx])
        assert np.array_equal(some[0], long_pos[idx]) and np.array_equal(some[1], long_rot[idx])
        assert some[0].flags.c_contiguous and some[0].dtype == np.float64
    assert forward_kinematics(sk.parents, m.translations[:0], m.rotations[:0])[0].shape == (0, len(sk), 3)
    # Translations that broadcast (the rest offsets on every frame), as retargeting passes them.
    rest = forward_kinematics(sk.parents, sk.offsets[None], m.rotations)[0]
    assert np.array_equal(rest, forward_kinematics(sk.parents, np.broadcast_to(sk.offsets, m.translations.shape),
                                                   m.rotations)[0])


def test_motion_fk_is_kept_but_follows_edits_and_hands_out_new_arrays():
    m = read_clip("cmu/cmu_131_01_start_walk_stop.bvh").copy()   # edited below: not the shared one
    first = m.forward_kinematics()
    again = m.forward_kinematics()
    assert all(np.array_equal(a, b) and a is not b for a, b in zip(first, again))
    again[0][:] = 0.0                         # a caller editing what it got changes nothing kept
    assert np.array_equal(m.world_positions(), first[0])
    knee = m.skeleton.index("LeftKnee")
    m.rotations[300:, knee] = m.rotations[300:, knee][:, [1, 0, 2, 3]]   # edited in place
    edited = m.forward_kinematics()
    fresh = forward_kinematics(m.skeleton.parents, m.translations, m.rotations)
    assert not np.array_equal(edited[0], first[0])
    assert all(np.array_equal(a, b) for a, b in zip(edited, fresh))
    m.translations = m.translations + 1.0     # replaced
    assert np.array_equal(m.world_positions(),
                          forward_kinematics(m.skeleton.parents, m.translations, m.rotations)[0])
