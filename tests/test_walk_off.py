"""Walking off forward (docs/design.md §6, §9): the walk restarts from a forward stretch of
the walk clip, travels the way the body faces during lower_return and return, keeps the
approach's heading by default, and takes no turn that only the walk clip makes.

Measured on the real clips in tests/data: the CMU walk (it starts by stepping backward
and sideways and turns on the spot before it walks straight), the Bandai walks, and a
Bandai walk with a U-turn added in the middle (a walk that turns, as 100STYLE's do).
"""

from __future__ import annotations

import numpy as np
import pytest
from clips import read_clip

from painanim import anatomy, blend, pipeline, quat
from painanim.pipeline import walk as pwalk
from painanim.settings import PainSettings

BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"
CMU = "cmu/cmu_131_01_start_walk_stop.bvh"
BANDAI = "bandai/bandai_d2_walk_normal.bvh"
U_TURN_AT, U_TURN_SECONDS = 4.0, 1.2   # the fixture's U-turn: when it starts, how long it takes


def _travel_vs_facing(motion, first, last, seconds=0.2):
    """Degrees between the root's ground travel (over ``seconds``) and the facing (over 1 s)
    on the frames ``first .. last`` where the body walks (faster than 0.1 heights/s)."""
    world = motion.forward_kinematics()
    fps = motion.fps
    facing = anatomy.facing(motion, world=world, window=int(round(0.5 * fps)))
    vel = pwalk.ground_velocity(motion, seconds, world)
    speed = np.linalg.norm(vel, axis=-1)
    idx = np.arange(first, last + 1)
    idx = idx[speed[idx] > 0.1 * motion.figure_height()]
    cos = np.sum(vel[idx] * facing[idx], axis=-1) / speed[idx]
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def _u_turn_walk():
    """The Bandai walk turning about, path and facing together, over ``U_TURN_SECONDS``
    from ``U_TURN_AT``: it walks on the other way afterwards."""
    W = read_clip(BANDAI)
    t = np.arange(W.num_frames) / W.fps
    x = np.clip((t - U_TURN_AT) / U_TURN_SECONDS, 0.0, 1.0)
    return pwalk.steer(W, np.pi * (1.0 - np.cos(np.pi * x)) / 2.0)


def _heading(motion, frame):
    return float(pwalk.walk_heading(motion)[frame])


def _off(a, b):
    return abs(float((a - b + np.pi) % (2 * np.pi) - np.pi))


@pytest.mark.parametrize("walk", [CMU, BANDAI, "bandai/bandai_d1_walk_tired.bvh"])
def test_travel_follows_the_facing_while_walking_off(walk):
    res = pipeline.make_it_hurt(read_clip(walk), read_clip(BOXING), PainSettings())
    for name in ("lower_return", "return"):
        _, first, last = res.stage(name)
        angles = _travel_vs_facing(res.motion, first, last)
        assert len(angles) > 0 and angles.max() <= 30.0, (walk, name, angles.max())


def test_the_cmu_walk_range_is_its_forward_stretch():
    """The CMU take steps backward and turns on the spot (frames 100-135 at 30 fps)
    before it walks straight; none of that is in its walking range."""
    W = read_clip(CMU)
    first, last = pwalk.walking_range(W)
    assert (last - first + 1) / W.fps >= pwalk.MIN_FORWARD_SECONDS
    angles = _travel_vs_facing(W, first, last, 0.5)
    assert angles.max() <= pwalk.FORWARD_DEGREES + 1e-9
    heading = pwalk.walk_heading(W)[first:last + 1]
    assert np.ptp(np.degrees(heading)) < 30.0


def test_steer_turns_the_path_with_the_facing():
    W = read_clip(BANDAI)
    turned = _u_turn_walk()
    t = np.arange(W.num_frames) / W.fps
    x = np.clip((t - U_TURN_AT) / U_TURN_SECONDS, 0.0, 1.0)
    turn = np.pi * (1.0 - np.cos(np.pi * x)) / 2.0
    assert np.allclose(turned.root_positions()[0], W.root_positions()[0])
    # Every frame's facing turns by its angle...
    f0, f1 = anatomy.facing(W), anatomy.facing(turned)
    assert np.allclose(quat.rotate(blend.yaw(W, turn), f0), f1, atol=1e-9)
    # ...and every step of the root's path by the angle of the frame it starts from,
    # so the travel keeps its angle to the facing; the height is the clip's.
    r0, r1 = W.root_positions(), turned.root_positions()
    up = W.up_vector
    step0, step1 = np.diff(r0, axis=0), np.diff(r1, axis=0)
    flat0 = step0 - (step0 @ up)[:, None] * up
    assert np.allclose(quat.rotate(blend.yaw(W, turn[:-1]), flat0), step1 - (step1 @ up)[:, None] * up, atol=1e-6)
    assert np.allclose(r0 @ up, r1 @ up)
    late = int(round((U_TURN_AT + U_TURN_SECONDS + 0.6) * W.fps))
    h0, h1 = pwalk.walk_heading(W), pwalk.walk_heading(turned)
    assert abs(np.degrees(h1[late] - h0[late]) - 180.0) < 1.0
    h = W.hips_index()   # below the joint that carries the root motion, nothing changes
    assert np.array_equal(turned.rotations[:, h + 1:], W.rotations[:, h + 1:])


def test_a_turn_only_the_walk_clip_makes_is_not_taken():
    """The walk clip U-turns in its middle; the walk-off keeps the approach's heading to
    the end of the result."""
    W = _u_turn_walk()
    res = pipeline.make_it_hurt(W, read_clip(BOXING), PainSettings(walk_off_heading="approach"))
    first, last = pwalk.walking_range(W)
    turn_frame = int(round(U_TURN_AT * W.fps))
    assert last < turn_frame or first > turn_frame + U_TURN_SECONDS * W.fps
    _, a0, a1 = res.stage("approach")
    goal = _heading(res.motion, a1 - 15)
    _, r0, r1 = res.stage("return")
    heading = pwalk.walk_heading(res.motion)
    worst = max(_off(h, goal) for h in heading[r0:r1 + 1])
    assert np.degrees(worst) < 30.0
    assert _travel_vs_facing(res.motion, r0, r1).max() <= 30.0


def test_a_turn_inside_the_walk_range_the_user_gives_is_taken():
    W = _u_turn_walk()
    start = int(round((U_TURN_AT - 2.0) * W.fps))
    s = PainSettings(walk_range=(start, W.num_frames - 1))
    res = pipeline.make_it_hurt(W, read_clip(BOXING), s)
    heading = pwalk.walk_heading(res.motion)
    _, r0, r1 = res.stage("return")
    _, l0, _ = res.stage("lower_return")
    assert np.degrees(_off(heading[r1 - 15], heading[l0 + 15])) > 150.0


def test_the_walk_off_can_keep_the_approach_heading():
    """The boxer gets up facing about 30 degrees off the way he came; with "approach" he
    walks off the way he came, by default ("clip") the way he faces."""
    W, R = read_clip(BANDAI), read_clip(BOXING)
    keep = pipeline.make_it_hurt(W, R, PainSettings(walk_off_heading="approach"))
    clip = pipeline.make_it_hurt(W, R, PainSettings())
    _, _, a1 = keep.stage("approach")
    goal = _heading(keep.motion, a1 - 15)
    end = keep.motion.num_frames - 16
    assert np.degrees(_off(_heading(keep.motion, end), goal)) < 8.0
    _, l0, _ = clip.stage("lower_return")
    hurt = float(anatomy.heading(clip.motion.frames(l0 - 1, l0))[0])
    assert np.degrees(_off(_heading(clip.motion, end), goal)) > 20.0
    assert np.degrees(_off(_heading(clip.motion, end), hurt)) < 10.0
    # Up to the walk-off, both are the same.
    assert np.array_equal(keep.base_motion.rotations[:l0], clip.base_motion.rotations[:l0])


def test_the_setting_is_checked():
    with pytest.raises(ValueError, match="walk_off_heading"):
        PainSettings(walk_off_heading="sideways").validate()
