"""Aligned blends and partial blends (paper §6.1-§6.3, docs/design.md §2-§3) on real clips."""

import numpy as np
import pytest
from clips import read_clip as _read

from painanim import blend, curves, quat, roles, space
from painanim.motion import Motion, Skeleton, rest_translations


@pytest.fixture(scope="module")
def walk():
    return _read("bandai/bandai_d2_walk_normal.bvh")


@pytest.fixture(scope="module")
def wave():
    return _read("bandai/bandai_d2_wave_right_hand.bvh")


@pytest.fixture(scope="module")
def cmu():
    return _read("cmu/cmu_131_01_start_walk_stop.bvh")


# -- helpers ------------------------------------------------------------------------------------

def _jumps(pos):
    """Largest frame-to-frame move of any joint, per step ``(F-1,)``."""
    return np.linalg.norm(np.diff(pos, axis=0), axis=2).max(axis=1)


def _pop_ratio(out, a_motion, frame_a, b_motion, frame_b, t_b):
    """Largest jump over the transition (the steps into, through and out of it) over the
    largest jump of either source within t_b frames before and after its blend frame."""
    j = _jumps(out.world_positions())
    lo = max(frame_a - 1, 0)
    trans = j[lo:frame_a + t_b].max()
    ja = _jumps(a_motion.world_positions())[max(frame_a - t_b, 0):frame_a + t_b].max()
    jb = _jumps(b_motion.world_positions())[max(frame_b - t_b, 0):frame_b + t_b].max()
    return trans / max(ja, jb), trans, ja, jb


def _bone_length_error(m):
    """Largest |bone length - rest length| over frames and joints, root-motion chain excluded."""
    pos = m.world_positions()
    sk = m.skeleton
    free = set(sk.chain(m.hips_index()))
    js = [j for j in range(1, len(sk)) if j not in free]
    par = sk.parents[js]
    lengths = np.linalg.norm(pos[:, js] - pos[:, par], axis=2)
    return float(np.abs(lengths - sk.bone_lengths()[js]).max())


def _snapshot(*motions):
    return [(m.translations.copy(), m.rotations.copy(), m.skeleton.offsets.copy()) for m in motions]


def _unchanged(motions, snap):
    for m, (t, q, o) in zip(motions, snap):
        np.testing.assert_array_equal(m.translations, t)
        np.testing.assert_array_equal(m.rotations, q)
        np.testing.assert_array_equal(m.skeleton.offsets, o)


def _synthetic(F=40, heading_deg=0.0, speed=(0.0, 0.0, 1.0), height=10.0, swing=0.3, up="Y"):
    """Root, spine, head, two thighs and shins, one arm: walks along ``speed`` with the
    given heading (Y up unless ``up`` says Z)."""
    names = ["root", "spine", "head", "thigh_l", "shin_l", "thigh_r", "shin_r", "arm_r", "forearm_r"]
    parents = [-1, 0, 1, 0, 3, 0, 5, 1, 7]
    offsets = np.array([[0, 0, 0], [0, 3, 0], [0, 3, 0], [1, 0, 0], [0, -5, 0], [-1, 0, 0], [0, -5, 0],
                        [-2, 2, 0], [0, -3, 0]], dtype=float)
    sk = Skeleton(names, parents, offsets)
    t = rest_translations(sk, F)
    f = np.arange(F)
    t[:, 0] = np.array([0.0, height, 0.0]) + np.outer(f, speed)
    q = quat.identity((F, len(names)))
    q[:, 0] = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(heading_deg) + 0.05 * np.sin(f / 3.0))
    for j, s in ((3, 1.0), (5, -1.0), (7, -1.0)):
        q[:, j] = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), s * swing * np.sin(f / 4.0))
    q[:, 8] = quat.from_axis_angle(np.array([1.0, 0.0, 0.0]), 0.4 + 0.2 * np.sin(f / 5.0))
    m = Motion(sk, t, q, fps=30.0, name=f"synthetic{heading_deg:g}")
    if up == "Z":
        m = space.transform(m, space.axis_conversion("-Z", "Y", "Y", "Z"), 1.0, up="Z")
    return m


HIPS = (3, 5)


# -- heading ----------------------------------------------------------------------------------------

def test_heading_follows_the_walking_direction(walk, cmu):
    for m, frames in ((walk, slice(60, 240)), (cmu, slice(300, 700))):
        fwd = blend.facing(m, window=15)[frames]
        vel = np.diff(m.root_positions(), axis=0)[frames]
        vel[:, m.up_index] = 0.0
        vel /= np.linalg.norm(vel, axis=1, keepdims=True)
        assert np.median(np.sum(fwd * vel, axis=1)) > 0.95
        assert np.all(np.abs(fwd[:, m.up_index]) < 1e-12)
    # Bandai walks towards +Z: heading 0 in the Y-up convention, although its rest pose
    # lies along +X.
    h = np.degrees(blend.heading(walk, window=15))[60:240]
    assert np.abs(np.median(h)) < 10.0


def test_heading_convention_and_explicit_hips():
    m = _synthetic(heading_deg=90.0)
    h = blend.heading(m, hips=HIPS)
    np.testing.assert_allclose(np.degrees(h), 90.0 + np.degrees(0.05 * np.sin(np.arange(40) / 3.0)), atol=1e-9)
    # Turning by +h about +up takes heading 0 (+Z for Y up) to the facing.
    fwd = blend.facing(m, hips=HIPS)
    z = np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(quat.rotate(blend.yaw(m, h), z), fwd, atol=1e-12)


def test_heading_in_blender_space_is_the_same_turn(walk):
    b = space.to_blender(walk)
    R = space.axis_conversion("-Z", "Y", "Y", "Z")
    np.testing.assert_allclose(blend.facing(b), blend.facing(walk) @ R.T, atol=1e-9)
    d_file = np.diff(np.unwrap(blend.heading(walk)))
    d_blender = np.diff(np.unwrap(blend.heading(b)))
    np.testing.assert_allclose(d_blender, d_file, atol=1e-9)


# -- alignment ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("pair", ["bandai", "cmu"])
def test_alignment_modes(pair, walk, wave, cmu):
    A, a, B, b = (walk, 150, wave, 30) if pair == "bandai" else (cmu, 400, cmu, 650)
    snap = _snapshot(A, B)
    ra = A.root_positions()[a]
    rb = B.root_positions()[b]
    up = A.up_index
    g = list(A.ground_axes)

    ground = blend.align(B, b, A, a, "ground")
    rg = ground.root_positions()
    np.testing.assert_allclose(rg[b, g], ra[g], atol=1e-9)
    # B keeps its own height on every frame (the turn is about the vertical)
    np.testing.assert_allclose(rg[:, up], B.root_positions()[:, up], atol=1e-9)
    dh = np.degrees(blend.heading(ground)[b] - blend.heading(A)[a])
    assert abs((dh + 180.0) % 360.0 - 180.0) < 1.0
    assert _bone_length_error(ground) < 1e-9

    xyz = blend.align(B, b, A, a, "xyz")
    np.testing.assert_allclose(xyz.root_positions()[b], ra, atol=1e-9)
    body = B.skeleton.descendants(B.hips_index())
    shift = xyz.world_positions()[:, body] - B.world_positions()[:, body]
    np.testing.assert_allclose(shift, np.broadcast_to(ra - rb, shift.shape), atol=1e-9)

    none = blend.align(B, b, A, a, "none")
    np.testing.assert_array_equal(none.translations, B.translations)
    np.testing.assert_array_equal(none.rotations, B.rotations)
    _unchanged((A, B), snap)


def test_ground_alignment_turns_a_synthetic_pair():
    A = _synthetic(heading_deg=0.0, speed=(0.0, 0.0, 0.5), height=10.0)
    B = _synthetic(heading_deg=90.0, speed=(0.5, 0.0, 0.0), height=12.0)
    al = blend.alignment(B, 10, A, 20, "ground", hips=HIPS)
    h_a = blend.heading(A, hips=HIPS)[20]
    h_b = blend.heading(B, hips=HIPS)[10]
    assert al.angle == pytest.approx(abs(h_a - h_b), abs=1e-9)
    Bal = blend.align(B, 10, A, 20, "ground", hips=HIPS)
    assert blend.heading(Bal, hips=HIPS)[10] == pytest.approx(h_a, abs=1e-9)
    # After the turn, B walks the way A walks (up to the two clips' pelvis wobble).
    va = np.diff(A.root_positions(), axis=0)[20]
    vb_raw = np.diff(B.root_positions(), axis=0)[10]
    vb = np.diff(Bal.root_positions(), axis=0)[10]
    np.testing.assert_allclose(vb, quat.rotate(al.rotation, vb_raw), atol=1e-12)
    assert np.degrees(np.arccos(vb @ va / np.linalg.norm(va) / np.linalg.norm(vb))) < 6.0
    assert Bal.root_positions()[10, 1] == pytest.approx(12.0)


# -- blend ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("case", [
    ("bandai walk into wave", "walk", 150, "wave", 30, 30),
    ("bandai wave into walk", "wave", 60, "walk", 120, 30),
    ("cmu walk into later walk", "cmu", 400, "cmu", 650, 60),
    ("cmu walk into the start", "cmu", 300, "cmu", 100, 60),
])
def test_no_pop_and_rest_lengths_on_real_clips(case, walk, wave, cmu):
    clips = {"walk": walk, "wave": wave, "cmu": cmu}
    name, an, a, bn, b, t_b = case
    A, B = clips[an], clips[bn]
    out = blend.blend(A, a, B, b, t_b)
    ratio, trans, ja, jb = _pop_ratio(out, A, a, B, b, t_b)
    print(f"{name}: transition jump {trans:.3f}, sources {ja:.3f} / {jb:.3f}, ratio {ratio:.3f}")
    assert ratio <= 1.5
    assert _bone_length_error(out) < 1e-9 * A.figure_height()


def test_no_pop_on_a_synthetic_pair_with_a_turn():
    A = _synthetic(heading_deg=0.0, speed=(0.0, 0.0, 0.4))
    B = _synthetic(heading_deg=-120.0, speed=(-0.35, 0.0, -0.2), height=10.5, swing=0.6)
    out = blend.blend(A, 15, B, 5, 12, hips=HIPS)
    ratio, *_ = _pop_ratio(out, A, 15, B, 5, 12)
    assert ratio <= 1.5
    assert _bone_length_error(out) < 1e-12


def test_result_frames_follow_the_spec(walk, wave):
    a, b, t_b = 150, 30, 30
    out = blend.blend(walk, a, wave, b, t_b)
    bb = blend.align(wave, b, walk, a)
    assert out.num_frames == a + wave.num_frames - b
    np.testing.assert_array_equal(out.rotations[:a + 1], walk.rotations[:a + 1])  # r_0 = 0
    np.testing.assert_array_equal(out.translations[:a + 1], walk.translations[:a + 1])
    np.testing.assert_array_equal(out.rotations[a + t_b - 1:], bb.rotations[b + t_b - 1:])  # r_n = 1
    np.testing.assert_array_equal(out.translations[a + t_b - 1:], bb.translations[b + t_b - 1:])
    # Inside: every non-root joint is the shorter-arc slerp of the two local rotations.
    r = curves.ratio("ease_in_out", t_b)
    f = 11
    expect = quat.slerp(walk.rotations[a + f, 2:], bb.rotations[b + f, 2:], r[f])
    got = out.rotations[a + f, 2:]
    np.testing.assert_allclose(np.abs(np.sum(expect * got, axis=-1)), 1.0, atol=1e-12)
    # The root-motion joint (Bandai Hips) moves on the straight lerp of the two, not
    # around joint_Root.
    pa, pb, po = walk.root_positions()[a + f], bb.root_positions()[b + f], out.root_positions()[a + f]
    np.testing.assert_allclose(po, pa + r[f] * (pb - pa), atol=1e-9)


def test_every_curve_and_a_cut(walk, wave):
    for kind in curves.CURVES:
        out = blend.blend(walk, 100, wave, 40, 20, curve=kind)
        assert out.num_frames == 100 + wave.num_frames - 40
    cut = blend.blend(walk, 100, wave, 40, 1)
    bb = blend.align(wave, 40, walk, 100)
    np.testing.assert_array_equal(cut.rotations[:100], walk.rotations[:100])
    np.testing.assert_array_equal(cut.rotations[100:], bb.rotations[40:])


def test_bandai_turned_blend_does_not_swing_the_body(walk):
    """A 120-degree turn between A and B: a naive lerp of Bandai's Hips translation under
    a slerped joint_Root would swing the hips about the world origin mid-blend."""
    spin = blend.Alignment(quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(120.0)),
                           np.zeros(3), np.array([300.0, 0.0, -200.0]))
    turn = blend.transform_root(walk, spin)
    assert turn.hips_index() == walk.hips_index() == 1
    a, b, t_b = 120, 60, 30
    out = blend.blend(walk, a, turn, b, t_b)
    bb = blend.align(turn, b, walk, a)
    r = curves.ratio("ease_in_out", t_b)
    pa = walk.root_positions()[a:a + t_b]
    pb = bb.root_positions()[b:b + t_b]
    np.testing.assert_allclose(out.root_positions()[a:a + t_b], pa + r[:, None] * (pb - pa), atol=1e-9)
    ratio, *_ = _pop_ratio(out, walk, a, turn, b, t_b)
    assert ratio <= 1.5


def test_blend_in_blender_space_is_the_same_motion(walk, wave, cmu):
    R = space.axis_conversion("-Z", "Y", "Y", "Z")
    for A, a, B, b, t_b in ((walk, 150, wave, 30, 30), (cmu, 400, cmu, 650, 60)):
        s, _ = space.guess_scale(A)
        file_out = blend.blend(A, a, B, b, t_b).world_positions()
        bl_out = blend.blend(space.to_blender(A), a, space.to_blender(B), b, t_b)
        assert bl_out.up == "Z"
        np.testing.assert_allclose(bl_out.world_positions(), s * file_out @ R.T, atol=1e-6)


def test_blend_errors(walk, wave, cmu):
    with pytest.raises(ValueError, match="frame_a"):
        blend.blend(walk, walk.num_frames, wave, 0, 10)
    with pytest.raises(ValueError, match="frame_b"):
        blend.blend(walk, 0, wave, -1, 10)
    with pytest.raises(ValueError, match="past the end"):
        blend.blend(walk, walk.num_frames - 5, wave, 0, 10)
    with pytest.raises(ValueError, match="past the end"):
        blend.blend(walk, 0, wave, wave.num_frames - 5, 10)
    with pytest.raises(ValueError, match="skeletons differ"):
        blend.blend(walk, 10, cmu, 10, 10)
    with pytest.raises(ValueError, match="fps"):
        blend.blend(walk, 10, wave.replace(fps=60.0), 10, 10)
    with pytest.raises(ValueError, match="different spaces"):
        blend.blend(walk, 10, space.to_blender(wave), 10, 10)
    with pytest.raises(ValueError, match="ground, xyz, none"):
        blend.blend(walk, 10, wave, 10, 10, align="kovar")
    with pytest.raises(ValueError, match="ease_in_out"):
        blend.blend(walk, 10, wave, 10, 10, curve="smooth")
    with pytest.raises(ValueError, match="at least 1"):
        blend.blend(walk, 10, wave, 10, 0)
    moved = walk.copy()
    moved.skeleton.offsets[12] *= 1.1
    with pytest.raises(ValueError, match="rest offsets"):
        blend.blend(walk, 10, moved, 10, 10)


def test_inputs_not_mutated(walk, wave):
    snap = _snapshot(walk, wave)
    blend.blend(walk, 150, wave, 30, 30)
    blend.partial_blend(walk, 100, wave, 20, 30, blend.arm_weights(walk.skeleton))
    blend.overlay(walk, wave, blend.arm_weights(walk.skeleton))
    blend.blend_postures(walk.frames(0, 50), wave.frames(0, 50), np.linspace(0, 1, 50))
    blend.walk_and_wave(walk, wave)
    _unchanged((walk, wave), snap)


# -- blend_postures -------------------------------------------------------------------------------

def test_blend_postures_weights(walk, wave):
    A, B = walk.frames(100, 110), wave.frames(20, 30)
    J = len(walk.skeleton)
    np.testing.assert_array_equal(blend.blend_postures(A, B, 0.0).rotations, A.rotations)
    np.testing.assert_array_equal(blend.blend_postures(A, B, 1.0).rotations, B.rotations)
    np.testing.assert_array_equal(blend.blend_postures(A, B, 1.0).translations, B.translations)
    w = np.zeros((1, J))
    w[0, 13] = 1.0
    out = blend.blend_postures(A, B, w)
    np.testing.assert_array_equal(out.rotations[:, 13], B.rotations[:, 13])
    np.testing.assert_array_equal(np.delete(out.rotations, 13, axis=1), np.delete(A.rotations, 13, axis=1))
    half = blend.blend_postures(A, B, np.full(10, 0.5))
    ang_a = quat.angle(quat.mul(quat.conjugate(A.rotations[:, 2:]), half.rotations[:, 2:]))
    ang_b = quat.angle(quat.mul(quat.conjugate(B.rotations[:, 2:]), half.rotations[:, 2:]))
    np.testing.assert_allclose(ang_a, ang_b, atol=1e-9)  # the middle of the shorter arc
    assert np.all(ang_a <= np.pi / 2 + 1e-9)
    for bad in (np.zeros(7), np.zeros((10, 3)), 1.5, -0.1, np.full(10, np.nan)):
        with pytest.raises(ValueError):
            blend.blend_postures(A, B, bad)
    with pytest.raises(ValueError, match="equally long"):
        blend.blend_postures(A, wave.frames(0, 5), 0.5)


# -- partial blends (§6.3) ----------------------------------------------------------------------------

def test_partial_blend_reduces_to_blend_and_to_a(walk, wave):
    J = len(walk.skeleton)
    full = blend.partial_blend(walk, 150, wave, 30, 30, np.ones(J))
    ref = blend.blend(walk, 150, wave, 30, 30)
    np.testing.assert_array_equal(full.rotations, ref.rotations)
    np.testing.assert_array_equal(full.translations, ref.translations)
    none = blend.partial_blend(walk, 100, wave, 30, 30, np.zeros(J))
    n = min(walk.num_frames - 100, wave.num_frames - 30)
    assert none.num_frames == 100 + n
    np.testing.assert_array_equal(none.rotations, walk.rotations[:100 + n])
    np.testing.assert_array_equal(none.translations, walk.translations[:100 + n])


def test_partial_blend_lower_body_only(walk, wave):
    """The paper's decaying constraint (§9): the lower body moves to B, the upper stays A."""
    reg = roles.body_regions(walk.skeleton)
    p = reg["lower"]
    a, b, t_b = 100, 20, 30
    out = blend.partial_blend(walk, a, wave, b, t_b, p)
    bb = blend.align(wave, b, walk, a)
    n = out.num_frames - a
    upper = np.nonzero(reg["upper"])[0]
    lower = [j for j in np.nonzero(p)[0] if j not in walk.skeleton.chain(walk.hips_index())]
    np.testing.assert_array_equal(out.rotations[a:, upper], walk.rotations[a:a + n][:, upper])
    np.testing.assert_array_equal(out.rotations[a + t_b - 1:, lower], bb.rotations[b + t_b - 1:b + n][:, lower])
    # the root translation follows the root-motion joint's weight: to B's aligned path
    np.testing.assert_allclose(out.root_positions()[a + t_b - 1:], bb.root_positions()[b + t_b - 1:b + n], atol=1e-9)
    assert _bone_length_error(out) < 1e-9
    ratio, *_ = _pop_ratio(out, walk, a, wave, b, t_b)
    assert ratio <= 1.5


def test_partial_blend_weight_shapes(walk, wave):
    J = len(walk.skeleton)
    a, b, t_b = 100, 20, 10
    n = min(walk.num_frames - a, wave.num_frames - b)
    p_t = np.tile(blend.arm_weights(walk.skeleton), (t_b, 1))
    p_n = np.tile(blend.arm_weights(walk.skeleton), (n, 1))
    one = blend.partial_blend(walk, a, wave, b, t_b, blend.arm_weights(walk.skeleton))
    np.testing.assert_array_equal(blend.partial_blend(walk, a, wave, b, t_b, p_t).rotations, one.rotations)
    np.testing.assert_array_equal(blend.partial_blend(walk, a, wave, b, t_b, p_n).rotations, one.rotations)
    # r_fj = p_fj * r_f: half weight on the arm gives the half-way slerp at the end
    half = blend.partial_blend(walk, a, wave, b, t_b, 0.5 * blend.arm_weights(walk.skeleton))
    bb = blend.align(wave, b, walk, a)
    f = t_b + 5
    expect = quat.slerp(walk.rotations[a + f, 12], bb.rotations[b + f, 12], 0.5)
    assert abs(np.dot(expect, half.rotations[a + f, 12])) == pytest.approx(1.0, abs=1e-12)
    for bad in (np.ones(J - 1), np.ones((t_b + 1, J)), 2.0 * np.ones(J)):
        with pytest.raises(ValueError):
            blend.partial_blend(walk, a, wave, b, t_b, bad)


def test_walk_and_wave(walk, wave):
    """A = walk, B = wave, p = 1 on the right arm from the clavicle to the fingers."""
    out = blend.walk_and_wave(walk, wave)
    n = out.num_frames
    assert n == min(walk.num_frames, wave.num_frames)
    sk = walk.skeleton
    reg = roles.body_regions(sk)
    arm = np.nonzero(reg["right_arm"])[0]
    rm = roles.detect(sk)
    assert sk.index(rm.joint_of("clavicle_r")) in arm and sk.index(rm.joint_of("hand_r")) in arm
    keep = np.nonzero(reg["right_arm"] == 0)[0]
    W = walk.frames(0, n)
    # legs, root and torso are the walk's exactly, in local and in world terms
    np.testing.assert_array_equal(out.rotations[:, keep], W.rotations[:, keep])
    np.testing.assert_array_equal(out.translations[:, keep], W.translations[:, keep])
    legs = np.nonzero(reg["lower"])[0]
    np.testing.assert_array_equal(out.world_positions()[:, legs], W.world_positions()[:, legs])
    np.testing.assert_array_equal(out.root_positions(), W.root_positions())
    # the right arm's local rotations are the wave's
    np.testing.assert_array_equal(out.rotations[:, arm], wave.rotations[:n, arm])
    # the hand rises above the shoulder where the wave's does
    up = walk.up_index
    hand, shoulder = sk.index(rm.joint_of("hand_r")), sk.index(rm.joint_of("upper_arm_r"))
    pw, po = wave.world_positions()[:n], out.world_positions()
    wave_up = pw[:, hand, up] - pw[:, shoulder, up]
    out_up = po[:, hand, up] - po[:, shoulder, up]
    raised = wave_up > 10.0  # cm, clearly above
    assert raised.sum() > 0.5 * n
    assert np.all(out_up[raised] > 0.0)
    print(f"walk_and_wave: hand above shoulder on {raised.sum()} of {n} frames; "
          f"lowest raised hand {out_up[raised].min():.1f} cm above the shoulder")
    # ground speed equals the walk's
    g = list(walk.ground_axes)
    sp_out = np.linalg.norm(np.diff(out.root_positions()[:, g], axis=0), axis=1)
    sp_walk = np.linalg.norm(np.diff(W.root_positions()[:, g], axis=0), axis=1)
    np.testing.assert_array_equal(sp_out, sp_walk)
    assert sp_walk[30:].mean() * walk.fps > 80.0  # it is walking, cm/s
    assert _bone_length_error(out) < 1e-9


def test_overlay_options_and_errors(walk, wave):
    w = blend.arm_weights(walk.skeleton)
    part = blend.overlay(walk, wave, w, frame_a=50, frame_b=10, num_frames=40)
    assert part.num_frames == 40
    np.testing.assert_array_equal(part.rotations[:, 12], wave.rotations[10:50, 12])
    np.testing.assert_array_equal(part.rotations[:, 3], walk.rotations[50:90, 3])
    with pytest.raises(ValueError, match="does not fit"):
        blend.overlay(walk, wave, w, num_frames=wave.num_frames + 1)
    with pytest.raises(ValueError, match="'right' or 'left'"):
        blend.arm_weights(walk.skeleton, "middle")
    with pytest.raises(ValueError, match="unknown body region"):
        blend.region_weights(walk.skeleton, "tail")
    np.testing.assert_array_equal(blend.region_weights(walk.skeleton, "left_leg", "right_leg"),
                                  np.maximum(roles.body_regions(walk.skeleton)["left_leg"],
                                             roles.body_regions(walk.skeleton)["right_leg"]))
