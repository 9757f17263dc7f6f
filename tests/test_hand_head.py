"""The hand laid on the head, and the arm's bones out of it (docs/design.md §4, §8).

On a held frame the palm rests on the head at the impact point with the hand's plane
tangent to the head sphere there, so neither the hand nor its fingers enter the skull;
the upper arm and forearm are turned out of it.  Real clips, real runs of make_it_hurt.
"""

import numpy as np
import pytest
from clips import read_clip

from painanim import anatomy, body, pipeline, quat, reach, space
from painanim import quality as Q
from painanim.pipeline import hand as hand_stage
from painanim.settings import PainSettings

BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"
WALKS = {"bandai_exhausted": "bandai/bandai_d2_walk_exhausted.bvh", "cmu": "cmu/cmu_131_01_start_walk_stop.bvh"}


def _cm(motion) -> float:
    """Centimetres on a 1.7 m body per unit of the motion."""
    return 170.0 / anatomy.figure_height(motion)


@pytest.fixture(scope="module", params=list(WALKS))
def boxing_run(request):
    walk = space.to_blender(read_clip(WALKS[request.param]))
    return pipeline.make_it_hurt(walk, space.to_blender(read_clip(BOXING)), PainSettings())


def test_hand_and_fingers_stay_out_of_the_head_on_a_boxing_run(boxing_run):
    """The quality figure's bones (every bone of the reaching arm down to the End Sites,
    docs/design.md §8) never inside the head sphere on a held frame, and the body's hand
    and finger capsules (with their radii) on the skull, not in it; the palm on the
    impact point.  (On main before the hand was laid: 0.7 and 1.4 s inside, the hand's
    End Site up to 2.8 cm deep; what is left is a frame or two as the release starts.)"""
    r = boxing_run
    m, rep = r.motion, r.report
    cm = _cm(m)
    q = rep.quality
    held = slice(r.stage("hand_hold")[1], r.stage("hand_hold")[2] + 1)
    head, _ = Q.clearances(Q.Clip(m), rep.hand, held, m.figure_height() / 1.7)
    assert head.min() >= 0.0
    assert q.head_inside_seconds <= 0.1
    world = m.forward_kinematics()
    gap = body.clearance(m, body.limb_names(rep.hand), ("head",), world=world)[held, :, 0] * cm
    print(f"{rep.hand} arm, held frames: least clearance upper arm, forearm, hand, fingers "
          f"{np.round(gap.min(axis=0), 2)} cm; quality head clearance held {head.min() * cm:.2f} cm, "
          f"all hand stages {q.head_clearance * cm:.2f} cm")
    # the hand's capsule is 0.8 of the palm's depth: a palm on the skull leaves it about at
    # the surface (the palm measured on the result is a little off the one laid: 0.5 cm in)
    assert gap[:, 2].min() > -1.0 and gap[:, 3].min() > -0.5
    assert rep.palm_error_max * cm < 1.0
    assert rep.bone_length_error * cm < 1e-6


def _held_reach(m, side="left"):
    """A reach of ``side``'s palm to the rear of the head, with the pipeline's head room."""
    rolemap = anatomy.detect_roles(m.skeleton)
    world = m.forward_kinematics()
    b = body.body_model(m, rolemap=rolemap, world=world)
    contact = anatomy.palm_point(m, side, rolemap=rolemap, world=world)
    room = hand_stage._head_room(b, side, world, contact)
    fps = m.fps
    start, t_hand = int(0.4 * fps), int(0.5 * fps)
    prof = reach.reach_profile(m.num_frames, start, t_hand, start + t_hand + int(2.0 * fps), t_hand)
    res = reach.hand_to_impact(m, prof, hand=side, contact=contact, head=room)
    plain = reach.hand_to_impact(m, prof, hand=side, contact=contact)
    return res, plain, prof, room


def test_the_held_hand_lies_tangent_to_the_head():
    """With the head room, the palm's side faces the head's centre on the held frames (the
    hand's plane tangent to the sphere at the palm), the wrist to fingertip line runs
    outside the sphere, the palm stays on the target and the bones keep their lengths;
    without it the boxer's held hand points into the skull."""
    m = read_clip(BOXING).frames(1700, 2300)
    res, plain, prof, room = _held_reach(m)
    out = res.motion
    u, f, h = res.joints
    held = np.arange(*prof.hold)
    along = room.tip / np.linalg.norm(room.tip)
    side = room.palm - (room.palm @ along) * along
    side /= np.linalg.norm(side)
    cm = _cm(m)
    for mo, laid in ((out, True), (plain.motion, False)):
        pos, rot = mo.forward_kinematics()
        palm = reach.contact_positions(mo, h, res.contact, (pos, rot))
        into = room.centre - palm
        into /= np.linalg.norm(into, axis=1)[:, None]
        facing = np.degrees(np.arccos(np.clip(np.sum(quat.rotate(rot[:, h], side) * into, axis=1), -1, 1)))
        wrist, tip = pos[:, h], pos[:, h] + quat.rotate(rot[:, h], room.tip)
        gap = body.segment_distance(wrist, tip, room.centre, room.centre) - room.radius
        print(f"laid={laid}: palm side off the head's centre {np.median(facing[held]):.1f} deg (median), "
              f"up to {facing[held].max():.1f} deg, "
              f"hand line to the head {gap[held].min() * cm:.2f} cm")
        if laid:
            # (the laid hand's rotation is averaged over a few frames, so it does not flick
            # with the head's kinks: a few degrees off where the head turns fast)
            assert np.median(facing[held]) < 3.0 and facing[held].max() < 15.0
            assert gap[held].min() > 0.0
            assert np.linalg.norm(palm - res.target, axis=1)[held].max() * cm < 1.0
        else:
            assert gap[held].min() < 0.0
    lengths = np.linalg.norm(out.world_positions()[:, 1:] - out.world_positions()[:, m.skeleton.parents[1:]], axis=2)
    assert np.abs(lengths - m.skeleton.bone_lengths()[1:]).max() < 1e-9 * m.figure_height()
    # only the reaching arm moves, and only on the frames the hand is constrained
    idle = prof.weight == 0.0
    np.testing.assert_array_equal(out.rotations[idle & (prof.bump == 0.0)], m.rotations[idle & (prof.bump == 0.0)])
    changed = set(np.nonzero(np.any(out.rotations != m.rotations, axis=(0, 2)))[0].tolist())
    assert changed == {u, f, h}
