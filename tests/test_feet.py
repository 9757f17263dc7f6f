"""Feet (docs/design.md §8): foot contacts on the shared walks, planted feet in the result.

Real clips (tests/data), at the output rate (30 fps) and at their own.
"""

import numpy as np
import pytest
from clips import read_clip

from painanim import contacts, resample, space
from painanim.motiongraph import runs, stationary_frames
from painanim.pipeline.walk import steady_start

WALKS = {"cmu": "cmu/cmu_131_01_start_walk_stop.bvh", "bandai_normal": "bandai/bandai_d2_walk_normal.bvh",
         "bandai_tired": "bandai/bandai_d1_walk_tired.bvh", "bandai_exhausted": "bandai/bandai_d2_walk_exhausted.bvh"}
BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"


def _walk(name, fps=30):
    m = space.to_blender(read_clip(WALKS[name]))
    return resample.resample(m, fps) if fps else m


def _steady(m):
    # the longest moving stretch (walking_range is the forward one: 1.8 s of the CMU take)
    starts, stops = runs(~stationary_frames(m))
    k = int(np.argmax(stops - starts))
    first, last = int(starts[k]), int(stops[k] - 1)
    return steady_start(m, first, last), last


@pytest.mark.parametrize("name", list(WALKS))
def test_steps_alternate_and_stance_is_a_walks_share(name):
    m = _walk(name)
    c = contacts.foot_contacts(m)
    a, b = _steady(m)
    planted = c.planted[a:b + 1]
    landings, shares = [], []
    for side in range(2):
        starts, _ = runs(planted[:, side])
        starts = starts[starts > 0]  # a stance already under way at the start is no landing
        landings += [(int(f), side) for f in starts]
        shares += [planted[x:y, side].mean() for x, y in zip(starts[:-1], starts[1:])]
    landings.sort()
    order = [side for _, side in landings]
    assert len(order) >= 4, f"{name}: only {len(order)} steps"
    assert all(x != y for x, y in zip(order, order[1:])), f"{name}: steps {order} do not alternate"
    share = float(np.median(shares))
    assert 0.5 <= share <= 0.68, f"{name}: stance is {share:.2f} of a gait cycle"
    # a foot is planted by its heel or its toe; both are seen
    assert c.heel[a:b + 1].any(axis=0).all() and c.toe[a:b + 1].any(axis=0).all()
    # at least one foot is down most of the time (a walk has no flight phase)
    assert planted.any(axis=1).mean() > 0.9


@pytest.mark.parametrize("name", list(WALKS))
def test_planted_points_stay_put_and_free_ones_move(name):
    m = _walk(name)
    c = contacts.foot_contacts(m)
    pos = m.world_positions()
    for side in range(2):
        ankle = pos[:, c.ankles[side]]
        speed = np.linalg.norm(np.gradient(ankle, axis=0), axis=-1) * m.fps
        scale = m.figure_height() / 1.7
        assert np.median(speed[c.heel[:, side]]) < 0.15 * scale
        assert np.median(speed[~c.planted[:, side]]) > 1.0 * scale
        lift = ankle[:, 2] - c.floor
        assert np.percentile(lift[c.heel[:, side]], 95) < c.levels[side, 0] + contacts.RELEASE_HEIGHT * scale


def test_contacts_do_not_depend_on_space_unit_or_rate():
    """File space (Y up, the clip's unit) and Blender space (Z up, metres) give the same
    contacts; the clip's own 120 fps gives them at the same times as 30 fps, within a frame."""
    raw = read_clip(WALKS["cmu"])
    a = contacts.foot_contacts(resample.resample(raw, 30))
    b = contacts.foot_contacts(_walk("cmu"))
    np.testing.assert_array_equal(a.heel, b.heel)
    np.testing.assert_array_equal(a.toe, b.toe)
    fast = contacts.foot_contacts(_walk("cmu", None))
    slow = b.planted
    coarse = fast.planted[::4][:len(slow)]
    assert (coarse != slow).mean() < 0.05


def test_the_reaction_clip_has_contacts_and_inputs_are_not_mutated():
    m = resample.resample(space.to_blender(read_clip(BOXING)), 30)
    before = m.rotations.copy(), m.translations.copy()
    c = contacts.foot_contacts(m)
    np.testing.assert_array_equal(before[0], m.rotations)
    np.testing.assert_array_equal(before[1], m.translations)
    assert c.heel.shape == (m.num_frames, 2) and c.toe.shape == (m.num_frames, 2)
    # the boxer stands, steps, falls and sits: mostly planted, never all the time
    share = c.planted.mean(axis=0)
    assert np.all((share > 0.6) & (share < 0.98))


# -- planted feet in the result (pipeline/feet.py) ----------------------------------------------

@pytest.fixture(scope="module")
def walk_off_runs():
    from painanim import pipeline
    from painanim.settings import PainSettings

    boxing = space.to_blender(read_clip(BOXING))
    walk = space.to_blender(read_clip(WALKS["bandai_exhausted"]))
    # the reaction to the clip's last frame (the boxer mid-step), held as the walk restarts
    held = dict(reaction_range=(595 / 30, (boxing.num_frames - 1) / boxing.fps), range_unit="seconds")
    return (pipeline.make_it_hurt(walk, boxing, PainSettings(feet="blended", **held)),
            pipeline.make_it_hurt(walk, boxing, PainSettings(**held)))


def _heel_slides(motion, contacts_, heel, first, stop):
    """Largest horizontal travel of a heel-planted ankle over one run in frames first..stop-1."""
    pos = motion.world_positions()
    worst = 0.0
    for side in range(2):
        ankle = pos[:, contacts_.ankles[side], :2]
        for a, b in zip(*runs(heel[first:stop, side])):
            h = ankle[first + a:first + b]
            worst = max(worst, float(np.linalg.norm(h[:, None] - h[None], axis=-1).max()))
    return worst


def test_planted_feet_stay_planted_through_the_walk_off(walk_off_runs):
    from painanim.pipeline import feet
    from painanim.pipeline.sources import SourceFrames

    blended, planted = walk_off_runs
    src = SourceFrames(*planted.extras["source_frames"].T.copy())
    body = [s for s in planted.stages if s[0] in feet.PLANTED_STAGES + ("approach", "impact", "hurt_loop",
                                                                         "recovery")]
    _, first, _ = planted.stage("lower_return")
    stop = planted.stage("return")[1] + round(planted.motion.fps * 1.0)   # return_seconds: the upper body back
    blend = stop - planted.stage("return")[1]    # the legs' blend into the walk lasts as long
    p = feet.plant_feet(blended.base_motion, src, body, planted.extras["walk"], planted.extras["reaction"], until=stop,
                        hold_legs=blend)
    np.testing.assert_allclose(p.motion.rotations, planted.base_motion.rotations, atol=1e-12)
    c = contacts.foot_contacts(planted.extras["walk"])
    before = _heel_slides(blended.base_motion, c, p.heel, first, stop)
    after = _heel_slides(planted.base_motion, c, p.heel, first, stop)
    scale = planted.motion.figure_height() / 1.7
    assert after <= max(0.02 * scale, 0.5 * before), f"heel slide {after:.3f} m (blended: {before:.3f} m)"


def test_feet_pass_turns_only_the_legs_there_and_keeps_bones(walk_off_runs):
    blended, planted = walk_off_runs
    sk = planted.motion.skeleton
    q0, q1 = blended.base_motion.rotations, planted.base_motion.rotations
    changed = np.abs(q0 - q1).max(axis=2) > 0
    frames = np.nonzero(changed.any(axis=1))[0]
    joints = set(np.nonzero(changed.any(axis=0))[0].tolist())
    c = contacts.foot_contacts(planted.extras["walk"])
    legs = set()
    for a in c.ankles:
        legs |= {int(a), int(sk.parents[a]), int(sk.parents[sk.parents[a]])}
    assert joints and joints <= legs
    assert frames.min() >= planted.stage("hurt_loop")[1] and frames.max() < planted.report.full_return_frame
    _, a, b = planted.stage("recovery")
    assert not changed[a:b + 1].any()    # the get-up is the reaction as it is (the loop's feet have stepped back)
    # the root only comes down (where a leg cannot reach its planted foot), a little, smoothly
    from painanim.pipeline import feet

    m0, m1 = blended.base_motion, planted.base_motion
    hip = m1.hips_index()
    moved = np.abs(m0.translations - m1.translations).max(axis=2) > 0
    assert set(np.nonzero(moved.any(axis=0))[0].tolist()) <= {hip}
    drop = (m0.world_positions()[:, hip] - m1.world_positions()[:, hip]) @ m1.up_vector
    scale = m1.figure_height() / 1.7
    assert drop.min() > -1e-9 and drop.max() <= feet.DROP_MAX * scale + 1e-9
    assert np.abs(np.diff(drop, 2)).max() * m1.fps ** 2 < 2.0 * scale, "the root's drop pops"
    assert not moved[:planted.stage("hurt_loop")[1]].any() and not moved[planted.report.full_return_frame:].any()
    # bone lengths exact; the knee never straighter than full extension
    pos = planted.base_motion.world_positions()
    for a in c.ankles:
        shin, thigh = sk.parents[a], sk.parents[sk.parents[a]]
        full = np.linalg.norm(sk.offsets[shin]) + np.linalg.norm(sk.offsets[a])
        np.testing.assert_allclose(np.linalg.norm(pos[:, a] - pos[:, shin], axis=-1), np.linalg.norm(sk.offsets[a]))
        assert np.linalg.norm(pos[:, a] - pos[:, thigh], axis=-1).max() < full
    # after the full return the result is still the aligned walk
    assert planted.report.final_walk_error < 1e-9 * planted.motion.figure_height()


def _split_shins(m):
    """``m`` with a segment joint halfway down each shin (Rigify's ``DEF-shin.L.001`` kind:
    no role, identity rotation): the same pose, one more joint per leg."""
    from painanim import quat
    from painanim.motion import Skeleton

    sk = m.skeleton
    ankles = {sk.index("LeftAnkle"), sk.index("RightAnkle")}
    order, new_of = [], {}
    for j in range(len(sk)):
        if j in ankles:
            order.append(("seg", j))
        new_of[j] = len(order)
        order.append(("joint", j))
    names, parents, offsets, ends, cols = [], [], [], [], []
    for kind, j in order:
        if kind == "seg":
            names.append(sk.names[j] + "Segment")
            parents.append(new_of[int(sk.parents[j])])
            offsets.append(sk.offsets[j] / 2)
            ends.append(np.full(3, np.nan))
            cols.append(None)
        else:
            names.append(sk.names[j])
            parents.append(new_of[j] - 1 if j in ankles else (new_of[int(sk.parents[j])] if sk.parents[j] >= 0 else -1))
            offsets.append(sk.offsets[j] / 2 if j in ankles else sk.offsets[j])
            ends.append(sk.end_sites[j])
            cols.append(j)
    skel = Skeleton(names, parents, np.array(offsets), np.array(ends))
    F = m.num_frames
    tr = np.stack([np.broadcast_to(offsets[i], (F, 3)) if c is None or (c in ankles) else m.translations[:, c]
                   for i, c in enumerate(cols)], axis=1)
    rot = np.stack([quat.identity((F,)) if c is None else m.rotations[:, c] for c in cols], axis=1)
    return m.replace(skeleton=skel, translations=tr, rotations=rot)


def test_planted_feet_bend_the_knee_not_a_shin_segment():
    """Thigh and shin come from the bone roles: with a segment joint between knee and
    ankle (Rigify's B-bone segments), the pass turns hip and knee and leaves the segment."""
    from painanim import pipeline
    from painanim.pipeline import feet
    from painanim.settings import PainSettings

    boxing = space.to_blender(read_clip(BOXING))
    walk = space.to_blender(read_clip(WALKS["bandai_exhausted"]))
    split = _split_shins(boxing)
    common = [split.skeleton.index(n) for n in boxing.skeleton.names]
    np.testing.assert_allclose(split.world_positions()[:, common], boxing.world_positions(), atol=1e-9)
    r = pipeline.make_it_hurt(walk, split, PainSettings(hand="left"))
    sk = r.motion.skeleton
    c = contacts.foot_contacts(r.extras["walk"])
    assert [[sk.names[j] for j in leg] for leg in feet._legs(r.base_motion, c)] == \
        [["LeftHip", "LeftKnee", "LeftAnkle"], ["RightHip", "RightKnee", "RightAnkle"]]
    blended = pipeline.make_it_hurt(walk, split, PainSettings(hand="left", feet="blended"))
    changed = np.abs(blended.base_motion.rotations - r.base_motion.rotations).max(axis=(0, 2)) > 1e-9
    assert {sk.names[j] for j in np.nonzero(changed)[0]} <= {"LeftHip", "LeftKnee", "LeftAnkle", "RightHip",
                                                             "RightKnee", "RightAnkle"}
    assert changed[sk.index("LeftKnee")] or changed[sk.index("RightKnee")]


def test_a_dragged_foot_steps_from_rest_and_lands_where_the_blend_is():
    """A planted foot that a blend drags at a steady speed (1 cm a frame) is held still,
    then steps: the step leaves the held spot at rest (no jump to the blend's speed) and
    lands on the blend's foot (offset zero), lifted on an arc that starts and ends flat."""
    from painanim.pipeline import feet

    n, v, step = 40, 0.01, 9
    excess = np.zeros((n, 4))
    excess[:, 0] = v
    out, held, arc = feet._offsets(np.ones(n, dtype=bool), excess, 6, reach=0.08, step=step)
    world = np.arange(n) * v + out[:, 0]          # the blend's foot plus the offset
    t = int(np.argmax(~held))
    assert t > 0 and not held[t:t + step].any() and held[t + step]
    np.testing.assert_allclose(np.diff(world[:t]), 0.0, atol=1e-12)     # held still
    assert abs(world[t] - world[t - 1]) < 0.3 * v     # the step starts at rest (not at the blend's 1 cm a frame)
    assert abs(out[t + step, 0]) < 1e-12 and abs(out[t + step - 1, 0]) < 0.1 * v * step
    assert np.all(np.diff(world[t - 1:t + step + 1]) >= -1e-12)          # forward only
    assert arc[t] < 0.15 and arc[t + step - 1] < 0.15 and arc.max() > 0.9


def test_a_landed_foot_keeps_its_own_clips_height_at_the_walk_off():
    """The LaFAN1 fall take stands in the last hurt pose on ankles about 3 cm lower than the
    Bandai walk's planted ones: at the walk-off a foot that only the hurt pose plants is held
    at that pose's planted height (the blend of the two), not lifted to the walk's."""
    from painanim import pipeline

    walk = _walk("bandai_normal", None)
    r = pipeline.make_it_hurt(walk, space.to_blender(read_clip("lafan1/fallAndGetUp3_subject1.bvh")))
    _, first, _ = r.stage("lower_return")
    z = contacts.foot_points(r.base_motion)[first - 3:first + 7, :, 2]      # 0.33 s around it
    rise = np.abs(z - z[0]).max()
    scale = r.motion.figure_height() / 1.7
    assert rise < 0.015 * scale, f"a foot point moves {100 * rise:.1f} cm up or down as the walk-off starts"


def test_a_target_on_the_ankle_gives_the_leg_back_as_it_is():
    """The leg IK asked to put the ankle where it is returns the leg as it is, within a few
    millimetres where a nearly straight leg bends out of its thigh's hinge (the seated
    boxer's knees, bent outside that hinge, moved up to 4.6 cm: a knee jump wherever the
    pass started or stopped)."""
    from painanim import pipeline
    from painanim.pipeline import feet
    from painanim.reach import elbow_hinge
    from painanim.settings import PainSettings

    walk = space.to_blender(read_clip(WALKS["bandai_exhausted"]))
    r = pipeline.make_it_hurt(walk, space.to_blender(read_clip(BOXING)), PainSettings(feet="blended"))
    m = r.base_motion
    world = m.forward_kinematics()
    rot = m.rotations.copy()
    idx = np.arange(m.num_frames)
    for leg in feet._legs(m, contacts.foot_contacts(r.extras["walk"])):
        feet._solve_leg(rot, world, m.skeleton.parents, leg, world[0][:, leg[2]], idx, elbow_hinge(m, leg, world),
                        world[1][:, leg[2]])
    moved = np.linalg.norm(m.replace(rotations=rot).world_positions() - world[0], axis=-1).max()
    assert moved < 0.01 * m.figure_height() / 1.7, f"a joint moved {100 * moved:.2f} cm"


def _knee_jerk(motion, legs, first, stop):
    """The largest frame-to-frame change of a knee's bend speed (deg/frame^2), frames first..stop-1."""
    pos = motion.world_positions()
    worst = 0.0
    for t, s, a in legs:
        u, v = pos[:, s] - pos[:, t], pos[:, a] - pos[:, s]
        cos = np.sum(u * v, axis=-1) / (np.linalg.norm(u, axis=-1) * np.linalg.norm(v, axis=-1))
        bend = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        worst = max(worst, float(np.abs(np.diff(bend[first:stop], 2)).max()))
    return worst


@pytest.mark.parametrize("take", ["lafan1/fallAndGetUp3_subject1.bvh", "lafan1/push1_subject2.bvh"])
def test_the_hurt_loop_of_a_standing_take_keeps_its_feet_still(take):
    """A LaFAN1 take's hurt loop stands still; blended, its transitions put two runs' feet
    apart (glide 15-20x the take's own, slides of 10-12 cm), and the feet following the
    take's own small drifts through a loop of many runs crept 7-10 cm (push).  Planted,
    a held foot stays put through the whole loop (its heel rolling towards the toe as the
    take's does), the root comes down where a straight standing leg cannot reach it, and a
    foot left off steps back before the walk-off: every stance slides at most
    max(2 cm, the take's own) and the feet glide at most 1.2x the take's; the knees are
    no jerkier than the blend's; the recovery after the loop is the take as it is."""
    from painanim import pipeline
    from painanim.pipeline import feet
    from painanim.settings import PainSettings

    walk, reaction = _walk("bandai_normal", None), space.to_blender(read_clip(take))
    blended = pipeline.make_it_hurt(walk, reaction, PainSettings(feet="blended"))
    r = pipeline.make_it_hurt(walk, reaction)
    q = r.report.quality
    st = next(s for s in q.stages if s.stage == "hurt_loop")
    limit = max(0.02 * q.unit_scale, st.source_slide)
    assert st.slide <= limit, f"slide {100 * st.slide:.1f} cm (limit {100 * limit:.1f})"
    assert st.glide <= 1.2 * st.source_glide, \
        f"glide {100 * st.glide:.2f} cm/s (the take's {100 * st.source_glide:.2f})"
    assert not {"slide:hurt_loop", "glide:hurt_loop"} & set(q.over_limit)
    rec = [s for s in q.stages if s.stage == "recovery"]
    assert all(s.glide <= s.source_glide + 1e-9 for s in rec)
    legs = feet._legs(r.base_motion, contacts.foot_contacts(r.extras["walk"]))
    _, first, _ = r.stage("hurt_loop")
    stop = r.report.full_return_frame
    jerk, was = _knee_jerk(r.base_motion, legs, first, stop), _knee_jerk(blended.base_motion, legs, first, stop)
    assert jerk <= was + 0.5, f"a knee pops: {jerk:.1f} deg/frame^2 (blended {was:.1f})"


def test_a_loop_going_straight_into_the_walk_off_hands_it_its_feet():
    """The LaFAN1 push's loop runs up to the walk-off (no recovery between): a foot held off
    where the held hurt pose has it (7 cm on the right, 4 cm on the left before) steps
    back before the loop ends, so the walk-off starts from the pose's own feet."""
    from painanim import pipeline
    from painanim.pipeline import feet
    from painanim.pipeline.sources import SourceFrames
    from painanim.settings import PainSettings

    walk, reaction = _walk("bandai_normal", None), space.to_blender(read_clip("lafan1/push1_subject2.bvh"))
    r = pipeline.make_it_hurt(walk, reaction)
    blended = pipeline.make_it_hurt(walk, reaction, PainSettings(feet="blended"))
    _, _, last = r.stage("hurt_loop")
    assert r.stage("lower_return")[1] == last + 1
    src = SourceFrames(*r.extras["source_frames"].T.copy())
    body = [s for s in r.stages if s[0] in pipeline.BODY_STAGES]
    until = r.stage("return")[1] + round(r.motion.fps * 1.0)   # return_seconds: the upper body back
    p = feet.plant_feet(blended.base_motion, src, body, r.extras["walk"], r.extras["reaction"], until=until,
                        hold_legs=until - r.stage("return")[1])
    np.testing.assert_allclose(p.motion.rotations, r.base_motion.rotations, atol=1e-12)
    off = np.linalg.norm(p.offset[last, :, :2], axis=-1)
    assert off.max() < 0.015 * r.motion.figure_height() / 1.7, f"feet {100 * off} cm off at the loop's end"


def test_a_foot_the_walk_off_blends_through_the_floor_is_lifted_out_of_it():
    """The LaFAN1 get-up (its frames 276-420) ends crouched: the walk-off blends its legs
    joint by joint into the Bandai walk's and swung the left foot 21 cm under the floor
    (CMU walk: 22 cm). A free foot the blend puts below its planted height is lifted out."""
    from painanim import pipeline
    from painanim.settings import PainSettings

    getup = space.to_blender(read_clip("lafan1/fallAndGetUp3_subject1.bvh").frames(276, 420))
    walk = _walk("bandai_normal", None)
    for feet, worst in (("blended", -0.15), ("planted", -0.015)):
        # event 1: the fall the clip ends in, so the walk-off starts from the floor
        r = pipeline.make_it_hurt(walk, getup, PainSettings(feet=feet, reaction_event=1))
        _, first, last = r.stage("lower_return")
        deepest = contacts.foot_points(r.base_motion)[first:last + 1, :, 2].min() - r.report.quality.reaction_floor
        scale = r.motion.figure_height() / 1.7
        assert (deepest < worst * scale) if feet == "blended" else (deepest > worst * scale), \
            f"{feet}: a foot point {100 * deepest:.1f} cm under the floor"


@pytest.mark.parametrize("name", list(WALKS))
def test_a_walk_played_as_it_is_comes_back_as_it_is(name):
    """A result that is the walk frame for frame (its legs the walk's alone) is given back
    unchanged: its feet move as the walk's, stand where the walk's stand, and a free foot
    the walk itself dips below its planted height (the CMU walk's toe, 5 cm on a few frames
    of the swing) is left there, not lifted (a lift that was not eased, one frame on and off)."""
    from painanim.pipeline import feet
    from painanim.pipeline.sources import SourceFrames

    walk = _walk(name)
    n = walk.num_frames
    none = SourceFrames.empty(n)
    sources = SourceFrames(np.arange(n, dtype=float), none.walk_in, none.reaction, none.reaction_in)
    got = feet.plant_feet(walk, sources, [("lower_return", 0, n - 1)], walk, walk).motion
    moved = np.abs(contacts.foot_points(got) - contacts.foot_points(walk)).max()
    assert moved < 1e-6 * walk.figure_height(), f"a foot point moved {100 * moved:.2f} cm"
