"""tools/independent.py, the quality figures recomputed without painanim.quality, against
the project's own on a real result: where both have been checked by hand they agree, and
the independent figures see the defects put in."""

import sys

import numpy as np
import pytest
from clips import REPO, read_clip
from skeleton_fixtures import mirrored

from painanim import pipeline
from painanim import quality as Q
from painanim.settings import PainSettings

sys.path.insert(0, str(REPO / "tools"))
import independent as I  # noqa: E402

CMU = "cmu/cmu_131_01_start_walk_stop.bvh"
BANDAI = "bandai/bandai_d2_walk_normal.bvh"
BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"


@pytest.fixture(scope="module")
def result():
    return pipeline.make_it_hurt(read_clip(CMU), read_clip(BOXING), PainSettings())


def test_head_frames_agree_and_exact_segments_go_deeper():
    """The reaching arm inside the head sphere: the independent exact segment distance finds
    every frame the project's 5 samples a bone find (and at most 3 more), at least as deep,
    and within 1.5 cm of it (CMU x boxing: 238 / 236 frames, 6.6 / 5.7 cm, checked on the
    contact sheet).  (The default hand now stays out of the head: the right hand, made to
    hold the rear across the body, still enters it as the release starts, 7 frames at 4.6 cm.)"""
    result = pipeline.make_it_hurt(read_clip(CMU), read_clip(BOXING), PainSettings(hand="right"))
    m = result.motion
    u = m.figure_height() / 1.7
    lo, hi = result.stage("hand_reach")[1], result.stage("hand_release")[2]
    mine = I.head_depth(I.World(m, u), (result.report.hand[0],))[lo:hi + 1]
    ours, _ = Q.clearances(Q.Clip(m), result.report.hand, slice(lo, hi + 1), u)
    assert (ours < 0).sum() > 5   # (the hand laid on the head: 7 frames left inside)
    assert not ((ours < 0) & ~(mine > 0)).any()
    assert (mine > 0).sum() - (ours < 0).sum() <= 3
    assert -ours.min() - 1e-9 <= mine.max() <= -ours.min() + 0.015 * u


def test_floor_and_release_agree_per_stage(result):
    a, b = I.ours(result), I.figures(result)
    assert set(a["stages"]) == set(b["stages"])
    for name, st in a["stages"].items():
        assert st["floor_cm"] == pytest.approx(b["stages"][name]["floor_cm"], abs=0.5), name
    assert a["release_ratio"] == pytest.approx(b["release_ratio"], rel=0.05)
    assert a["head_inside_s"] == pytest.approx(b["head_inside_s"], abs=0.15)


def test_a_lifted_result_fails_the_floor_and_a_still_arm_is_frozen(result):
    """Lift the walk stages 4 cm and hold the free arm for 0.5 s: the independent figures
    flag the floor of the lifted stages and the frozen arm, and nothing else changes flag."""
    m = result.motion
    u = m.figure_height() / 1.7
    lo, hi = result.stage("return")[1:]
    t = m.translations.copy()
    t[lo:hi + 1, m.hips_index(), m.up_index] += 0.04 * u
    free = "left" if result.report.hand == "right" else "right"
    sk = m.skeleton
    groups = I.groups(I.World(m, u))
    _, arm = groups[f"{free}_arm"]
    r = m.rotations.copy()
    a = result.stage("hurt_loop")[1]
    n = int(0.5 * m.fps)
    for j in {k for b in arm for k in sk.descendants(b)}:
        r[a:a + n, j] = r[a, j]
    edited = pipeline.PainResult(m.replace(translations=t, rotations=r), result.stages, result.report,
                                 extras=result.extras)
    before, after = I.figures(result), I.figures(edited)
    assert after["stages"]["return"]["floor_cm"] == pytest.approx(before["stages"]["return"]["floor_cm"] + 4.0,
                                                                  abs=0.3)
    assert "floor:return" in after["over"] and "floor:return" not in before["over"]
    assert after["frozen"][f"{free}_arm"] >= 0.45 > before["frozen"][f"{free}_arm"]
    assert f"frozen:{free}_arm" in after["over"]


def test_the_mirrored_walk_still_walks_forward():
    """skeleton_fixtures.mirrored swaps the _L/_R suffixes too: the mirrored Bandai walk
    travels within a few degrees of the plain one's angle to its facing, not backwards."""
    walk = read_clip(BANDAI)
    u = walk.figure_height() / 1.7
    plain = I.travel(I.World(walk, u), 0, walk.num_frames)
    mir = mirrored(walk)
    assert mir.skeleton.names.index("Foot_R") == walk.skeleton.names.index("Foot_L")
    assert I.travel(I.World(mir, u), 0, walk.num_frames) == pytest.approx(plain, abs=2.0)
    assert plain < 60.0


def test_loop_repeats_sees_a_window_played_twice(result):
    """The result's own hurt loop (CMU x boxing default: none repeated, as the project's
    figure says) with its first 0.6 s played twice has repeated windows."""
    m = result.motion
    u = m.figure_height() / 1.7
    lo, hi = result.stage("hurt_loop")[1:]
    n = int(0.6 * m.fps)
    base = I.loop_repeats(I.World(m, u), lo, hi)
    src = np.arange(m.num_frames)
    src[lo + n:lo + 2 * n] = src[lo:lo + n]
    doubled = m.take(src)
    assert base == result.report.quality.loop_repeats == 0
    assert I.loop_repeats(I.World(doubled, u), lo, hi) > 0


def test_a_head_without_a_bone_is_centred_above_the_neck_line():
    """LaFAN1's Head ends in a zero-length End Site: the sphere's centre lies 8.5 cm from the
    head joint, on the neck-to-head line (a zero bone put it on the joint itself, and the
    arm on the face counted inside a sphere sunk into the neck)."""
    fall = read_clip("lafan1/fallAndGetUp3_subject1.bvh").frames(0, 60)
    u = fall.figure_height() / 1.7
    w = I.World(fall, u)
    h, n = I._role(fall.skeleton, w.rm, "head"), I._role(fall.skeleton, w.rm, "neck")
    assert np.linalg.norm(fall.skeleton.end_sites[h]) == 0
    c = I.head_centre(w)
    off = c - w.pos[:, h]
    line = w.pos[:, h] - w.pos[:, n]
    cos = np.sum(off * line, -1) / np.linalg.norm(off, axis=-1) / np.linalg.norm(line, axis=-1)
    assert np.linalg.norm(off, axis=-1) == pytest.approx(I.HEAD_R * u)
    assert cos.min() > 0.999
