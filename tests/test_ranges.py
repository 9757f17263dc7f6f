"""The parts of the clips the timeline uses (painanim.pipeline.ranges, docs/design.md §9),
on real takes: where an automatic reaction range ends."""

import numpy as np
from clips import read_clip

from painanim import contacts, events, pipeline, resample
from painanim.pipeline import ranges
from painanim.settings import PainSettings

BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"
CMU = "cmu/cmu_131_01_start_walk_stop.bvh"
TIRED = "bandai/bandai_d1_walk_tired.bvh"


def _boxing_30():
    box = resample.resample(read_clip(BOXING), 30.0)
    world = box.forward_kinematics()
    return box, world, contacts.foot_contacts(box, world)


def test_the_boxing_reaction_ends_with_both_feet_flat_not_mid_step():
    """The boxer is up at 30.4 s (frame 912 at 30 fps) and steps off; the clip's last
    frame (920) has the left foot in the air.  The automatic range ends on the last
    frame, after the get-up began and with the head near standing height, where both
    feet are flat on the floor (heel and toe), and the walk-off that follows has no
    foot stopping dead: the lower_return seam's acceleration is within 1.5x the
    sources' (the swinging foot held in mid-air gave 1.54x on CMU, 1.68x on Bandai
    tired)."""
    box, world, feet = _boxing_30()
    flat = (feet.heel & feet.toe).all(axis=1)
    head = events.signals(box, world).head
    evs = events.analyze(box, world)
    rising = max(e.first for e in evs if e.kind == "get_up")
    assert box.num_frames - 1 == 920 and not feet.planted[920].all()
    end = ranges.settled_end(box, rising, 920, world)
    assert rising < end < 920 and flat[end] and head[end] >= ranges.STANDING_HEAD
    assert not (flat[end + 1:] & (head[end + 1:] >= ranges.STANDING_HEAD)).any()
    for walk in (CMU, TIRED):
        res = pipeline.make_it_hurt(read_clip(walk), read_clip(BOXING), PainSettings())
        assert res.report.reaction_range[1] == end   # at the output rate
        seam = {b.stage: b.ratio for b in res.report.quality.boundaries}["lower_return"]
        assert seam <= 1.5, (walk, seam)


def test_a_range_already_ending_with_both_feet_flat_is_kept():
    """A standing stretch of the boxing clip (both feet flat, head up) ends where it ends."""
    box, world, feet = _boxing_30()
    ok = (feet.heel & feet.toe).all(axis=1) & (events.signals(box, world).head >= ranges.STANDING_HEAD)
    last = int(next(f for f in range(590, 40, -1) if ok[f - 40:f + 1].all()))
    assert ranges.settled_end(box, last - 30, last, world) == last


def test_an_end_with_no_settled_frame_near_it_stays():
    """Seated (the head far below standing height), nothing qualifies: the end stays."""
    box, world, _ = _boxing_30()
    assert events.signals(box, world).head[770:801].max() < ranges.STANDING_HEAD
    assert ranges.settled_end(box, 770, 800, world) == 800


def test_a_reaction_range_given_ends_where_it_is_given():
    """Only an automatic end moves: the clip's end given in seconds is kept."""
    box = read_clip(BOXING)
    end_s = (box.num_frames - 1) / box.fps
    res = pipeline.make_it_hurt(read_clip(CMU), box, PainSettings(reaction_range=(19.8, end_s), range_unit="seconds"))
    assert res.report.reaction_range[1] == 920
    assert np.isfinite(res.report.quality.worst_boundary_ratio)
