"""Reaction clips on the skeletons users bring (docs/design.md §1, §5, §10).

Mixamo exports (``mixamorig:`` names, six channels on every joint, ``HeadTop_End`` and eye
joints, a tab after ``Frames:``) built from the real boxing and LaFAN1 clips, a mirrored
(left-handed) boxing take, and LaFAN1 as the output skeleton.  Each must give the same
reaction as the clip it comes from: the same events, the struck side mirrored where the
clip is, a timeline whose stages tile the result and that ends in the walk.
"""

import numpy as np
import pytest
from clips import read_clip
from skeleton_fixtures import as_mixamo, mirrored, mixamo_name

from painanim import bvh, events, pipeline, resample
from painanim.settings import PainSettings

BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"
FALLS = "lafan1/fallAndGetUp3_subject1.bvh"
CMU = "cmu/cmu_131_01_start_walk_stop.bvh"
BANDAI = "bandai/bandai_d2_walk_normal.bvh"


@pytest.fixture(scope="module")
def mixamo_boxing(tmp_path_factory):
    return as_mixamo(read_clip(BOXING), tmp_path_factory.mktemp("mixamo") / "boxing.bvh")


def _complete(r):
    """The timeline checks every reaction must pass."""
    rep, F = r.report, r.motion.num_frames
    body = [s for s in r.stages if s[0] in pipeline.BODY_STAGES]
    assert [s[0] for s in body] == list(pipeline.BODY_STAGES)
    assert body[0][1] == 0 and body[-1][2] == F - 1
    assert all(b[1] == a[2] + 1 for a, b in zip(body, body[1:])), body
    height = r.motion.figure_height()
    assert rep.bone_length_error < 1e-6 * height
    assert rep.final_walk_frames > 0 and rep.final_walk_error < 1e-6 * height
    assert rep.palm_error_max < 0.01 * height
    assert np.all(np.isfinite(r.motion.rotations)) and np.all(np.isfinite(r.motion.translations))


def test_a_mixamo_file_reads_as_the_clip_it_was_made_from(mixamo_boxing, tmp_path):
    text = (tmp_path / "b.bvh")
    as_mixamo(read_clip(BOXING), text)
    head = text.read_text()
    assert f"\nFrames:\t{read_clip(BOXING).num_frames}\n" in head and "JOINT mixamorig:HeadTop_End" in head
    assert "JOINT mixamorig:LeftEye" in head
    assert head.count("CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation") == 24
    box = read_clip(BOXING)
    m = mixamo_boxing
    assert m.skeleton.names[0] == "mixamorig:Hips" and len(m.skeleton) == len(box.skeleton) + 3
    assert np.all(m.skeleton.position_channels)
    # every joint of the boxing clip lands where it was, frame by frame
    src = {n: i for i, n in enumerate(box.skeleton.names)}
    idx = [m.skeleton.index(mixamo_name(box.skeleton.names, n)) for n in box.skeleton.names]
    err = np.abs(m.world_positions()[:, idx] - box.world_positions()[:, list(src.values())]).max()
    assert err < 1e-5 * box.figure_height()


def test_bvh_write_follows_the_file_order_for_any_joint_order(tmp_path):
    """Joints appended after others (a leaf of the head after the legs) are written in the
    file's depth-first order with their own data columns."""
    box = read_clip(BOXING).frames(0, 40)
    from skeleton_fixtures import mixamo_motion

    m = mixamo_motion(box)
    assert m.skeleton.names[-1] == "mixamorig:RightEye"   # not depth first
    bvh.write(m, tmp_path / "w.bvh")
    back = bvh.read(tmp_path / "w.bvh")
    order = [back.skeleton.index(n) for n in m.skeleton.names]
    assert np.abs(back.world_positions()[:, order] - m.world_positions()).max() < 1e-6 * box.figure_height()


def test_a_mixamo_reaction_reacts_as_its_source_and_keeps_its_skeleton(mixamo_boxing):
    walk, box = read_clip(CMU), read_clip(BOXING)
    plain = pipeline.make_it_hurt(walk, box, PainSettings())
    r = pipeline.make_it_hurt(walk, mixamo_boxing, PainSettings())
    _complete(r)
    assert r.motion.skeleton.names[:2] == ["mixamorig:Hips", "mixamorig:Spine"]   # the reaction's skeleton
    a, b = plain.report, r.report
    assert (a.hit_frame, a.reaction_range, a.impact_side, a.event.kind) == \
           (b.hit_frame, b.reaction_range, b.impact_side, b.event.kind)
    assert b.impact_bone == "mixamorig:Head"
    # the same blows (stillness is measured over all joints, three more here: its edges may move)
    jolts = [[(e.kind, e.peak, e.from_side) for e in events.analyze(m) if e.kind != "settled"]
             for m in (box, mixamo_boxing)]
    assert jolts[0] == jolts[1]


def test_a_short_standing_hit_on_a_mixamo_skeleton_at_30_fps(mixamo_boxing):
    """1.7 s from just before the blow (19.6-21.3 s), as Mixamo ships hit reactions: 30 fps,
    the blow 0.2 s in, the clip ending mid-stagger with no still frame."""
    short = resample.resample(mixamo_boxing.frames(1960, 2131), 30.0)
    assert short.num_frames == 52 and short.fps == 30.0
    for walk in (CMU, BANDAI):
        r = pipeline.make_it_hurt(read_clip(walk), short, PainSettings())
        _complete(r)
        rep = r.report
        assert rep.loop_material == "settled tail"
        assert rep.event is not None and rep.event.peak <= 0.3 * 30 and "short reaction" in rep.event_reason
        assert rep.hit_frame <= rep.event.peak
        assert rep.impact_side == rep.event.from_side or (
            rep.impact_side == "back" and "cannot hold that side" in rep.impact_side_reason)


def test_a_get_up_from_lying_on_a_mixamo_skeleton(tmp_path):
    """A LaFAN1 get-up from the floor (the performer lying after a fall) written as Mixamo
    writes it: no blow in the clip, so the hand holds the paper's rear point."""
    getup = as_mixamo(read_clip(FALLS).frames(276, 420), tmp_path / "getup.bvh")
    kinds = [e.kind for e in events.analyze(getup)]
    assert "get_up" in kinds
    r = pipeline.make_it_hurt(read_clip(CMU), getup, PainSettings())
    _complete(r)
    assert r.motion.skeleton.names[0] == "mixamorig:Hips"


def test_a_mirrored_take_mirrors_the_events_and_the_side():
    walk, box = read_clip(CMU), read_clip(BOXING)
    mir = mirrored(box)
    swap = {"left": "right", "right": "left", "front": "front", "back": "back", None: None}
    ev, ev_m = events.analyze(box), events.analyze(mir)
    assert [(e.kind, e.peak) for e in ev] == [(e.kind, e.peak) for e in ev_m]
    lateral = [(swap[e.from_side], m.from_side) for e, m in zip(ev, ev_m) if e.from_side in ("left", "right")]
    assert lateral and all(a == b for a, b in lateral)
    # the right hand on the plain take is the left hand on the mirrored one
    plain = pipeline.make_it_hurt(walk, box, PainSettings(hand="right"))
    r = pipeline.make_it_hurt(walk, mir, PainSettings(hand="left"))
    _complete(r)
    assert (plain.report.hand, r.report.hand) == ("right", "left")
    assert swap[plain.report.impact_side] == r.report.impact_side
    assert plain.report.impact_side_reason.replace("right", "?").replace("left", "right").replace("?", "left") == \
        r.report.impact_side_reason
    assert plain.report.hit_frame == r.report.hit_frame
    assert plain.report.reaction_range == r.report.reaction_range


def test_lafan1_as_the_output_skeleton_and_retargeted_onto_a_walk():
    """The default output skeleton is the reaction's (LaFAN1's 22 joints); with
    skeleton="walk" the reaction is retargeted onto the walk's skeleton instead."""
    walk, falls = read_clip(CMU), read_clip(FALLS)
    r = pipeline.make_it_hurt(walk, falls, PainSettings(reaction_range=(240, 420)))
    _complete(r)
    assert r.motion.skeleton.names == falls.skeleton.names
    r = pipeline.make_it_hurt(walk, falls, PainSettings(reaction_range=(240, 420), skeleton="walk"))
    _complete(r)
    assert r.motion.skeleton.names == walk.skeleton.names


def test_an_automatic_hand_that_would_reach_through_the_head_gives_way_to_the_rear():
    """hand="auto": the nearer hand cannot hold its own side of the head smoothly here, and
    the other hand, reaching across, would pass its arm through the head: the rear, held by
    the struck side's hand, on the plain take and (mirrored) on the mirrored one."""
    walk, box = read_clip(CMU), read_clip(BOXING)
    for clip, side in ((box, "left"), (mirrored(box), "right")):
        # (the CMU walk from frame 456 at 120 fps, where its default range started before it
        # became the take's forward stretch: the case where the nearer hand cannot hold)
        rep = pipeline.make_it_hurt(walk, clip, PainSettings(hand="auto", walk_range=(456, 803))).report
        other = "right" if side == "left" else "left"
        assert (rep.impact_side, rep.hand) == ("back", side)
        assert f"the {other} arm would pass through the head reaching across" in rep.impact_side_reason
        assert rep.hand_options.arm_swing_ratio <= 1.5 and max(rep.hand_options.pop_ratio) <= 1.25
        assert rep.quality.head_inside_seconds < 1.0


def test_a_rest_pose_folded_along_one_axis_measures_its_standing_height():
    """LaFAN1's OFFSET rest pose lays legs and spine along one axis (1.21 m across): the
    figure's height comes from its bones (1.75 m, the standing head joint at 89 % of it,
    as the head model puts it); every other shared clip keeps its rest-pose extent."""
    for path in (FALLS, "lafan1/push1_subject2.bvh"):
        m = read_clip(path)
        h = m.figure_height()
        assert 165.0 < h < 185.0   # centimetres
        p = m.world_positions()
        u = m.up_index
        floor = np.percentile(p[..., u].min(axis=1), 5)
        head = np.percentile(p[:, m.skeleton.index("Head"), u] - floor, 95)
        assert 0.85 < head / h < 0.93
    for path, before in ((BOXING, 173.257351), (CMU, 24.26704), (BANDAI, 183.69605),
                         ("bandai/bandai_d1_byebye_wave.bvh", 193.69605)):
        assert abs(read_clip(path).figure_height() / before - 1.0) < 0.01


# -- reaction clips not in the shared set, each with walks on skeletons not seen before ------------

# 3ds Max Biped names (spaces, which the reader joins with "_"): no rig map has them
BIPED = {"joint_Root": "Bip01", "Hips": "Bip01 Pelvis", "Spine": "Bip01 Spine", "Chest": "Bip01 Spine1",
         "Neck": "Bip01 Neck", "Head": "Bip01 Head"}
for _s in "LR":
    BIPED.update({f"Shoulder_{_s}": f"Bip01 {_s} Clavicle", f"UpperArm_{_s}": f"Bip01 {_s} UpperArm",
                  f"LowerArm_{_s}": f"Bip01 {_s} Forearm", f"Hand_{_s}": f"Bip01 {_s} Hand",
                  f"UpperLeg_{_s}": f"Bip01 {_s} Thigh", f"LowerLeg_{_s}": f"Bip01 {_s} Calf",
                  f"Foot_{_s}": f"Bip01 {_s} Foot", f"Toes_{_s}": f"Bip01 {_s} Toe0"})


def as_biped(motion, path):
    """``motion`` (a Bandai clip) written with Biped joint names and read back."""
    import re

    bvh.write(motion, path)
    text = path.read_text()
    for old, new in BIPED.items():
        text = re.sub(rf"(JOINT|ROOT) {old}\b", rf"\1 {new}", text)
    path.write_text(text)
    return bvh.read(path)


@pytest.fixture(scope="module")
def unseen(tmp_path_factory, mixamo_boxing):
    """The reactions and walks: a 1.7-s standing hit on a Mixamo skeleton (30 fps, no still
    frame), a get-up from lying (LaFAN1 as Mixamo writes it, a range around one get-up,
    given in seconds), a stumble while running (LaFAN1: running at about 2 m/s into a
    fall, 29.9-35.3 s); the CMU walk, the CMU walk on a Mixamo skeleton and a Bandai walk
    with Biped names."""
    tmp = tmp_path_factory.mktemp("unseen")
    falls = read_clip(FALLS)
    reactions = {
        "standing_hit": (resample.resample(mixamo_boxing.frames(1960, 2131), 30.0), {}),
        "get_up": (as_mixamo(falls, tmp / "falls.bvh"), {"range_unit": "seconds", "reaction_range": (9.3, 13.0)}),
        "running_stumble": (falls, {"range_unit": "seconds", "reaction_range": (29.9, 35.3)}),
    }
    walks = {"cmu": read_clip(CMU), "cmu_mixamo": as_mixamo(read_clip(CMU), tmp / "walk.bvh"),
             "bandai_biped": as_biped(read_clip(BANDAI), tmp / "biped.bvh")}
    return reactions, walks, {}


def _hand_holds_the_head(r):
    """The palm on the impact point (computed here from the result's joints, not taken
    from the report) on every hand_hold frame, within 1 % of the height."""
    from painanim import anatomy, quat

    rep, m = r.report, r.motion
    p, g = m.forward_kinematics()
    head = m.skeleton.index(rep.impact_bone)
    hand = anatomy.arm_joints(m.skeleton, rep.hand)[2]
    target = p[:, head] + quat.rotate(g[:, head], np.asarray(rep.impact_point)[None])
    palm = p[:, hand] + quat.rotate(g[:, hand], anatomy.palm_point(m, rep.hand)[None])
    _, lo, hi = r.stage("hand_hold")
    assert hi - lo > r.motion.fps   # held for more than a second
    gap = np.linalg.norm(palm[lo:hi + 1] - target[lo:hi + 1], axis=1)
    assert gap.max() < 0.01 * m.figure_height(), gap.max()


@pytest.mark.parametrize("walk", ["cmu", "cmu_mixamo", "bandai_biped"])
@pytest.mark.parametrize("case", ["standing_hit", "get_up", "running_stumble"])
def test_reactions_not_in_the_shared_set_with_walks_on_new_skeletons(unseen, case, walk):
    reactions, walks, _ = unseen
    reaction, kw = reactions[case]
    r = pipeline.make_it_hurt(walks[walk], reaction, PainSettings(**kw))
    _complete(r)                       # tiles, ends in the walk, bone lengths kept
    _hand_holds_the_head(r)
    rep = r.report
    assert r.motion.skeleton.names == reaction.skeleton.names   # the reaction's skeleton
    if rep.event is not None and rep.event.from_side is not None:
        # the struck side, or the rear where this arm cannot hold that side smoothly
        assert rep.impact_side == rep.event.from_side or (
            rep.impact_side == "back" and "cannot hold that side" in rep.impact_side_reason)
    else:   # no blow in the range (a get-up, a fall with no jolt before it): the paper's rear
        assert rep.impact_side == "back" and "paper" in rep.impact_side_reason
    if case == "standing_hit":
        assert rep.loop_material == "settled tail" and rep.event.kind in ("hit", "push")
    if case == "get_up":
        assert rep.reaction_range == [round(9.3 * 30), round(13.0 * 30)]
