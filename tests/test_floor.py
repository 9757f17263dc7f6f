"""One floor (docs/design.md §8): the walk stages stand where the reaction stands.

Measured independently of painanim.contacts: per stage, the median height of the lowest
foot point (ankles, toes) over frames where it is planted (the design's stance rule: within
3 cm of its 5th percentile and slower than 0.4 m/s), against the reaction clip's own.
Blender space (metres), default settings, the boxing clip as the reaction.
"""

import numpy as np
import pytest
from clips import read_clip

from painanim import pipeline, roles, space

WALKS = {"cmu": "cmu/cmu_131_01_start_walk_stop.bvh", "bandai_normal": "bandai/bandai_d2_walk_normal.bvh",
         "bandai_tired": "bandai/bandai_d1_walk_tired.bvh", "bandai_exhausted": "bandai/bandai_d2_walk_exhausted.bvh"}


def _stance_floor(motion, pos):
    sk = motion.skeleton
    rm = roles.detect(sk)
    feet = [rm.index(r, sk) for r in ("foot_l", "foot_r", "toe_l", "toe_r")]
    z = pos[:, feet, 2]
    k = np.argmin(z, axis=1)
    low = z[np.arange(len(k)), k]
    speed = np.linalg.norm(np.gradient(pos[:, feet], axis=0), axis=-1)[np.arange(len(k)), k] * motion.fps
    stance = (speed < 0.4) & (low < np.percentile(low, 5) + 0.03)
    return float(np.median(low[stance]))


@pytest.fixture(scope="module")
def boxing():
    return space.to_blender(read_clip("assimp/boxing_hit_stagger_fall_getup.bvh"))


@pytest.mark.parametrize("walk", list(WALKS))
def test_walk_stages_stand_on_the_reactions_floor(boxing, walk):
    r = pipeline.make_it_hurt(space.to_blender(read_clip(WALKS[walk])), boxing)
    reaction = r.extras["reaction"]
    floor = _stance_floor(reaction, reaction.world_positions())
    pos = r.motion.world_positions()
    # the CMU walk's own stance height varies by ~3 cm along the clip (ankle and toe joints
    # against the toe tips contacts.floor_height also reads): its forward stretch (frames
    # 133-187 at 30 fps), where the approach, the walk-off and the return play, gets that margin
    cmu = 0.035 if walk == "cmu" else 0.015
    limits = {"approach": cmu, "lower_return": cmu, "return": cmu}
    for name, limit in limits.items():
        _, a, b = r.stage(name)
        got = _stance_floor(r.motion, pos[a:b + 1])
        assert abs(got - floor) <= limit, f"{name}: floor {got:.3f} m vs the reaction's {floor:.3f} m"


def _with_tpose_frame0(motion):
    """``motion`` with frame 0 replaced by the rest pose at the rest place (a T-pose far
    from frame 1, as some captures start)."""
    from painanim import quat

    rot, tr = motion.rotations.copy(), motion.translations.copy()
    rot[0] = quat.identity(rot.shape[1:2])
    tr[0] = motion.skeleton.offsets
    return motion.replace(rotations=rot, translations=tr)


@pytest.mark.parametrize("walk, cut", [("cmu", 480), ("bandai_normal", 40)])
def test_a_tpose_frame_0_is_left_out_of_the_walk_with_a_warning(boxing, walk, cut):
    from painanim import contacts
    from painanim.pipeline.walk import walking_range

    clip = space.to_blender(read_clip(WALKS[walk])).frames(cut)   # it walks from its first frame
    fixture = _with_tpose_frame0(clip)
    assert not contacts.stray_frames(clip).any()
    np.testing.assert_array_equal(np.nonzero(contacts.stray_frames(fixture))[0], [0])
    with pytest.warns(contacts.StrayFrameWarning, match="frame.s. 0 .*left out of the default walk range"):
        first, _ = walking_range(fixture)
    assert first >= 1
    with pytest.warns(contacts.StrayFrameWarning):
        r = pipeline.make_it_hurt(fixture, boxing)
    reaction = r.extras["reaction"]
    floor = _stance_floor(reaction, reaction.world_positions())
    pos = r.motion.world_positions()
    hips = r.motion.hips_index()
    step = np.linalg.norm(np.diff(pos[:, hips], axis=0), axis=-1)
    assert step[0] < 5 * np.median(step[:40]) + 1e-3          # frame 0 is no T-pose
    _, a, b = r.stage("approach")
    got = _stance_floor(r.motion, pos[a:b + 1])
    limit = 0.035 if walk == "cmu" else 0.015   # the CMU walk's own stance height varies by ~3 cm (see above)
    assert abs(got - floor) <= limit, f"approach floor {got:.3f} m vs the reaction's {floor:.3f} m"


def test_an_outlier_frame_inside_a_clip_is_stray():
    from painanim import contacts

    clip = space.to_blender(read_clip(WALKS["bandai_normal"]))
    tr = clip.translations.copy()
    tr[100, clip.hips_index()] += np.array([0.0, 0.0, 1.5])     # one frame 1.5 m up
    stray = contacts.stray_frames(clip.replace(translations=tr))
    np.testing.assert_array_equal(np.nonzero(stray)[0], [100])


# -- the LaFAN1 takes: a rest pose that is not upright ------------------------------------------

LAFAN_PUSH = "lafan1/push1_subject2.bvh"


@pytest.mark.parametrize("walk", ["bandai_tired", "bandai_exhausted"])
def test_the_walk_off_stands_on_the_floor_of_a_lafan_push(walk):
    """Blending the LaFAN1 stance into the walk (a root blended in a line over legs blended
    joint by joint) sank or lifted the feet: every walk stage stands on the take's floor,
    and no slow foot point of the walk-off sinks into it."""
    take = space.to_blender(read_clip(LAFAN_PUSH))
    r = pipeline.make_it_hurt(space.to_blender(read_clip(WALKS[walk])), take)
    reaction = r.extras["reaction"]
    used = r.extras["source_frames"][:, 2]
    lo, hi = int(np.nanmin(used)), int(np.nanmax(used))
    floor = _stance_floor(reaction, reaction.world_positions()[lo:hi + 1])
    pos = r.motion.world_positions()
    for name in ("approach", "lower_return", "return"):
        _, a, b = r.stage(name)
        got = _stance_floor(r.motion, pos[a:b + 1])
        assert abs(got - floor) <= 0.015, f"{name}: floor {got:.3f} m vs the take's {floor:.3f} m"
    sk = r.motion.skeleton
    rm = roles.detect(sk)
    feet = [rm.index(x, sk) for x in ("foot_l", "foot_r", "toe_l", "toe_r")]
    _, a, b = r.stage("lower_return")
    z = pos[a:b + 1][:, feet, 2]
    speed = np.linalg.norm(np.gradient(pos[a:b + 1][:, feet], axis=0), axis=-1) * r.motion.fps
    assert z[speed < 0.4].min() > floor - 0.015
