"""A hand the settings chose, on the side away from the blow (docs/design.md §4).

The LaFAN1 push take is shoved from the right (its events say so): the right hand holds
the right side of the head.  With the Hand setting "left" the left arm would have to
reach across the face to that side, through the head; it holds the rear of the head
instead, and the report says why.  The same-side hand keeps the struck side.
"""

import pytest
from clips import read_clip

from painanim import pipeline
from painanim.settings import PainSettings

WALK = "bandai/bandai_d2_walk_normal.bvh"
PUSH = "lafan1/push1_subject2.bvh"


@pytest.fixture(scope="module")
def reports():
    walk, push = read_clip(WALK), read_clip(PUSH)
    return {hand: pipeline.make_it_hurt(walk, push, PainSettings(hand=hand)).report for hand in ("left", "right")}


def test_the_same_side_hand_holds_the_struck_side(reports):
    rep = reports["right"]
    assert (rep.hand, rep.impact_side) == ("right", "right")
    assert rep.impact_side_reason == "the blow came from the right"
    assert rep.quality.head_inside_seconds == 0.0


def test_the_far_hand_holds_the_rear_rather_than_reach_through_the_head(reports):
    rep = reports["left"]
    assert (rep.hand, rep.impact_side) == ("left", "back")
    assert rep.impact_side_reason == ("the blow came from the right, but the left arm (the Hand setting) would pass "
                                      "through the head reaching across to that side: the rear of the head")
    assert rep.quality.head_inside_seconds == 0.0      # reaching across: 3.4 s inside the head
    assert rep.palm_error_max * 1.7 / rep.figure_height < 0.01
