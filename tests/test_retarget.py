"""painanim.retarget on the real clips: walks onto the boxing skeleton, the boxing clip
onto the CMU skeleton, everything onto a Rigify-like A-pose armature (Z up, metres),
and the same armature written in Blender's bone-local frames with random rolls.

Checked on every frame (vectorised), all in the target's axes and units:

* feet: the target's lowest foot point is within 3 cm of the source's lowest foot
  point scaled by the leg ratio (same kinds of points on both: foot and toe joints,
  plus toe-tip End Sites when both skeletons have them);
* the head is above the pelvis;
* ground speed: the total ground-plane path of the root-motion joint, smoothed over
  0.25 s, equals the source's times the leg ratio within 10 % (per-frame speeds of
  mocap roots are too noisy to compare one by one);
* the left foot stays left of the hip centre in the heading frame wherever the source's
  is clearly left (by more than the difference in hip half-widths plus 1 cm, scaled:
  a narrower pelvis brings the feet that much closer to the midline);
* facing (the pelvis forward: up x (right hip -> left hip), on the ground plane)
  within 10 degrees of the source's;
* the knee turns about the hip axis (catches a bone twisted half a turn, which keeps
  joint positions right but breaks a skinned leg);
* inputs unchanged; a clip retargeted onto its own skeleton is unchanged (1e-6).
"""

from __future__ import annotations

import numpy as np
import pytest
from test_roles import REAL, real, rigify_like, rolled, unreal_like

from painanim import quat, resample, roles, space
from painanim import retarget as rt
from painanim.motion import Skeleton

CMU = "cmu/cmu_131_01_start_walk_stop.bvh"
BOXING = "assimp/boxing_hit_stagger_fall_getup.bvh"
WALKS = [CMU, "bandai/bandai_d2_walk_normal.bvh", "bandai/bandai_d2_walk_exhausted.bvh",
         "bandai/bandai_d1_walk_tired.bvh"]
CM_PER_UNIT = {"boxing": 1.0, "cmu": 100 * 0.0254 / 0.45, "rigify": 100.0}

_RIGIFY = {}


def rigify():
    if "a" not in _RIGIFY:
        _RIGIFY["a"] = rigify_like(45.0)
        _RIGIFY["b"] = rolled(_RIGIFY["a"])
    return _RIGIFY["a"]


def snapshot(motion):
    s = motion.skeleton
    return (motion.translations.copy(), motion.rotations.copy(), s.offsets.copy(), s.end_sites.copy(),
            list(s.names), s.parents.copy(), motion.fps, motion.up, motion.unit)


def assert_unchanged(motion, snap):
    now = snapshot(motion)
    for a, b in zip(snap, now):
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b, equal_nan=True)
        else:
            assert a == b


def smoothed_path(points, fps, ground):
    k = max(1, int(round(0.25 * fps)))
    ker = np.ones(k) / k
    xy = np.stack([np.convolve(points[:, a], ker, mode="valid") for a in ground], axis=1)
    return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())


def measure(source, out, cm_per_unit_source):
    """The on-every-frame quantities, in the target's axes and units."""
    src = source
    if src.up != out.up:
        src = space.transform(src, rt.axis_change(src.up, out.up), 1.0, up=out.up)
    srm, trm = roles.detect(src.skeleton), roles.detect(out.skeleton)
    si, ti = srm.indices(src.skeleton), trm.indices(out.skeleton)
    ratio = rt.leg_length(out.skeleton, trm) / rt.leg_length(src.skeleton, srm)
    u, up = out.up_index, out.up_vector
    ground = out.ground_axes
    sp, tp = src.world_positions(), out.world_positions()
    tips = rt.feet_have_tips(src.skeleton, srm) and rt.feet_have_tips(out.skeleton, trm)
    foot = np.abs(rt.lowest_foot(out, trm, tips) - ratio * rt.lowest_foot(src, srm, tips))

    def heading(p, i):
        lat = p[:, i["thigh_l"]] - p[:, i["thigh_r"]]
        f = np.cross(lat, up)
        f[:, u] = 0.0
        return f / np.linalg.norm(f, axis=1, keepdims=True)

    fs, ft = heading(sp, si), heading(tp, ti)
    facing = np.degrees(np.arccos(np.clip(np.sum(fs * ft, axis=1), -1.0, 1.0)))

    def left_offset(p, i, f):
        centre = 0.5 * (p[:, i["thigh_l"]] + p[:, i["thigh_r"]])
        return np.sum((p[:, i["foot_l"]] - centre) * np.cross(up, f), axis=1)

    ls, lt = left_offset(sp, si, fs), left_offset(tp, ti, ft)
    def half_w(p, i):
        return 0.5 * np.linalg.norm(p[i["thigh_l"]] - p[i["thigh_r"]])

    margin = abs(half_w(out.skeleton.rest_positions(), ti) / ratio - half_w(src.skeleton.rest_positions(), si))
    clearly_left = ls > margin + 1.0 / cm_per_unit_source
    return dict(
        ratio=ratio, foot=foot, facing=facing,
        head_above=tp[:, ti["head"], u] - tp[:, ti["pelvis"], u],
        left_ok=lt[clearly_left] > 0, left_checked=int(clearly_left.sum()),
        speed=smoothed_path(out.root_positions(), out.fps, ground)
        / (ratio * smoothed_path(src.root_positions(), src.fps, ground)))


def check(source, out, cm_per_unit_target, cm_per_unit_source):
    """Assert the on-every-frame checks; print the numbers (visible with pytest -s)."""
    m = measure(source, out, cm_per_unit_source)
    foot_cm = m["foot"].max() * cm_per_unit_target
    print(f"\n{source.name} -> {len(out.skeleton)}-joint {out.up}-up target: worst foot {foot_cm:.2f} cm, "
          f"worst facing {m['facing'].max():.2f} deg, speed ratio {m['speed']:.3f}, "
          f"left foot checked on {m['left_checked']}/{out.num_frames} frames, leg ratio {m['ratio']:.4f}")
    assert out.num_frames == source.num_frames and out.fps == source.fps
    assert foot_cm <= 3.0, f"lowest foot off the scaled source floor by {foot_cm:.2f} cm"
    assert np.all(m["head_above"] > 0), "head below the pelvis"
    assert abs(m["speed"] - 1.0) <= 0.10, f"ground speed ratio {m['speed']:.3f}"
    assert m["left_checked"] > 0.5 * source.num_frames
    assert np.all(m["left_ok"]), f"left foot crosses to the right on {np.sum(~m['left_ok'])} frames"
    assert m["facing"].max() <= 10.0, f"facing off by {m['facing'].max():.2f} deg"
    return m


def joint_angle(out, parent_role, child_role):
    """Largest rotation (degrees) of ``child_role``'s bone relative to ``parent_role``'s."""
    s = out.skeleton
    i = roles.detect(s).indices(s)
    _, g = out.forward_kinematics()
    rel = quat.mul(quat.conjugate(g[:, i[parent_role]]), g[:, i[child_role]])
    return float(np.degrees(quat.angle(rel)).max())


def knee_hinge_alignment(out):
    """Smallest |hinge axis . hip axis| over frames where a knee bends more than 20 deg,
    both legs; the hip axis is the target's rest left-right axis in the thigh's frame."""
    s = out.skeleton
    i = roles.detect(s).indices(s)
    _, g = out.forward_kinematics()
    rest = s.rest_positions()
    lat = rest[i["thigh_l"]] - rest[i["thigh_r"]]
    lat /= np.linalg.norm(lat)
    worst = 1.0
    for side in "lr":
        rel = quat.mul(quat.conjugate(g[:, i[f"thigh_{side}"]]), g[:, i[f"shin_{side}"]])
        bent = quat.angle(rel) > np.radians(20)
        axis = rel[bent, 1:] / np.linalg.norm(rel[bent, 1:], axis=1, keepdims=True)
        if bent.any():
            worst = min(worst, float(np.abs(axis @ lat).min()))
    return worst


# -- the checks ------------------------------------------------------------------------------------------
@pytest.mark.parametrize("walk", WALKS)
def test_walks_onto_the_boxing_skeleton(walk):
    src, box = real(walk), real(BOXING)
    snap_s, snap_t = snapshot(src), snapshot(box)
    out = rt.retarget(src, box.skeleton)
    assert out.skeleton.names == box.skeleton.names and out.num_frames == src.num_frames
    assert out.fps == src.fps and out.up == "Y"
    cm_src = CM_PER_UNIT["cmu"] if walk == CMU else 1.0
    check(src, out, 1.0, cm_src)
    assert knee_hinge_alignment(out) > 0.8
    if walk != CMU:
        # Bandai's rest has every bone along its local X, the right leg's frames mirrored:
        # the twist taken from that rest would turn the thighs half a turn about
        # themselves (hip angles of 180 deg); from the motion they stay a walk's ~30 deg.
        for parent, child in (("pelvis", "thigh_l"), ("pelvis", "thigh_r"), ("shin_l", "foot_l"), ("shin_r", "foot_r")):
            assert joint_angle(out, parent, child) < 60.0, (parent, child)
    assert_unchanged(src, snap_s)
    assert_unchanged(box, snap_t)


def test_boxing_onto_the_cmu_skeleton():
    src, cmu = real(BOXING), real(CMU)
    snap_s, snap_t = snapshot(src), snapshot(cmu)
    out = rt.retarget(src, cmu.skeleton)
    assert out.num_frames == 3070
    m = check(src, out, CM_PER_UNIT["cmu"], 1.0)
    assert 0.15 < m["ratio"] < 0.17  # cm -> CMU units (about 5.6 cm each) and a shorter leg
    assert_unchanged(src, snap_s)
    assert_unchanged(cmu, snap_t)


@pytest.mark.parametrize("clip", WALKS + [BOXING])
def test_onto_a_rigify_like_a_pose_armature(clip):
    """Z up, metres, arms 45 degrees down, twist/face/finger bones, root bone above the
    pelvis carrying the translation."""
    src, rig = real(clip), rigify()
    out = rt.retarget(src, rig, target_up="Z", target_unit="m")
    assert out.up == "Z" and out.unit == "m" and out.forward == "-Y"
    check(src, out, CM_PER_UNIT["rigify"], 1.0 if clip != CMU else CM_PER_UNIT["cmu"])
    if clip != BOXING:
        assert knee_hinge_alignment(out) > 0.8
    # only the root bone moves through translation; every other bone keeps its length
    assert np.allclose(out.translations[:, 1:], rig.offsets[None, 1:])
    # twist segments follow their bone: the upper arm and its .001 half share a rotation
    n = rig.names
    assert np.allclose(out.rotations[:, n.index("DEF-upper_arm.L.001")], [1, 0, 0, 0])


@pytest.mark.parametrize("clip", [CMU, "bandai/bandai_d2_walk_normal.bvh", BOXING])
def test_bone_rolls_and_rest_frames_do_not_matter(clip):
    """The same armature in Blender's bone-local frames (Y along each bone, random
    rolls): given its real rest rotations, the result is the same world pose, bone for
    bone (positions and orientations); without them the body still lands right and a
    warning says the twist is guessed."""
    src = real(clip)
    rig = rigify()
    rig_rolled, rest_local, R = _RIGIFY["b"]
    assert not rt.rest_is_upright(rig_rolled)
    a = rt.retarget(src, rig, target_up="Z", target_unit="m")
    b = rt.retarget(src, rig_rolled, target_up="Z", target_unit="m", target_rest=rest_local)
    pa, ga = a.forward_kinematics()
    pb, gb = b.forward_kinematics()
    assert np.abs(pa - pb).max() < 1e-6
    expect = quat.mul(ga, quat.from_matrix(R)[None])
    assert np.degrees(quat.angle(quat.mul(quat.conjugate(expect), gb))).max() < 1e-6
    c = rt.retarget(src, rig_rolled, target_up="Z", target_unit="m")
    assert any("not upright" in w for w in c.warnings)
    check(src, c, CM_PER_UNIT["rigify"], 1.0 if clip != CMU else CM_PER_UNIT["cmu"])
    idx = list(roles.detect(rig).indices(rig).values())
    assert np.abs(c.world_positions()[:, idx] - pa[:, idx]).max() < 0.03  # metres


@pytest.mark.parametrize("clip", [CMU, "bandai/bandai_d1_walk_tired.bvh"])
def test_onto_an_unreal_like_rig_with_ik_helpers(clip):
    """Root bone on the floor, IK helper chains and twist bones beside the limbs: the
    helpers keep their rest, the body follows."""
    src, rig = real(clip), unreal_like()
    out = rt.retarget(src, rig)
    check(src, out, 1.0, 1.0 if clip != CMU else CM_PER_UNIT["cmu"])
    assert knee_hinge_alignment(out) > 0.8
    for helper in ("ik_hand_gun", "ik_foot_l", "upperarm_twist_01_l"):
        assert np.allclose(out.rotations[:, rig.index(helper)], [1, 0, 0, 0])


def test_walk_onto_the_sideways_bandai_skeleton():
    """A target whose rest lies along +X: the body still lands right (bone directions
    and the pelvis frame do not need the twist), with a warning about the twist."""
    src, bandai = real(CMU), real("bandai/bandai_d2_walk_normal.bvh")
    out = rt.retarget(src, bandai.skeleton)
    assert any("not upright" in w for w in out.warnings)
    check(src, out, 1.0, CM_PER_UNIT["cmu"])


@pytest.mark.parametrize("path", REAL, ids=lambda p: p.name)
def test_self_retarget_is_identity(path):
    m = real(path)
    snap = snapshot(m)
    out = rt.retarget(m, m.skeleton)
    assert np.abs(out.rotations - m.rotations).max() < 1e-6
    assert np.abs(out.translations - m.translations).max() < 1e-6
    assert out.fps == m.fps and out.up == m.up and out.unit == m.unit
    assert_unchanged(m, snap)


# -- options ------------------------------------------------------------------------------------------------------
def test_fps_conversion_resamples_first():
    src, box = real(CMU), real(BOXING)
    out = rt.retarget(src, box.skeleton, fps=30)
    ref = rt.retarget(resample.resample(src, 30), box.skeleton)
    assert out.fps == 30 and out.num_frames == ref.num_frames == 249
    assert np.allclose(out.rotations, ref.rotations) and np.allclose(out.translations, ref.translations)
    check(resample.resample(src, 30), out, 1.0, CM_PER_UNIT["cmu"])


def test_target_up_changes_axes_only():
    """Onto the CMU skeleton in Z up: the same figure as in Y up, turned by Blender's
    axis mapping."""
    src, cmu = real(BOXING).frames(2000, 2400), real(CMU)
    y = rt.retarget(src, cmu.skeleton)
    z = rt.retarget(src, cmu.skeleton, target_up="Z")
    assert z.up == "Z"
    R = space.axis_conversion("-Z", "Y", "Y", "Z")
    assert np.abs(z.world_positions() - y.world_positions() @ R.T).max() < 1e-6


def test_target_as_motion_gives_up_and_unit():
    src, box = real("bandai/bandai_d2_walk_normal.bvh"), real(BOXING)
    target = space.to_blender(box.frames(0, 2))
    out = rt.retarget(src, target)
    assert out.up == "Z" and out.unit == "m"
    check(src, out, 100.0, 1.0)


def test_ground_clip_keeps_one_constant_lift():
    """ground="clip": the hip height is the source's scaled plus one constant; the
    default per-frame lift differs from it by a few centimetres at most."""
    src, box = real(CMU), real(BOXING)
    a = rt.retarget(src, box.skeleton, ground="clip")
    b = rt.retarget(src, box.skeleton)
    pel = roles.detect(box.skeleton).index("pelvis", box.skeleton)
    lift = b.world_positions()[:, pel, 1] - a.world_positions()[:, pel, 1]
    assert 0.5 < np.abs(lift).max() < 5.0
    assert np.abs(np.diff(lift)).max() < 0.5  # cm per 1/120 s: smooth, no pops
    with pytest.raises(ValueError, match="ground"):
        rt.retarget(src, box.skeleton, ground="feet")


def test_roles_can_be_given_or_overridden():
    src, box = real(CMU), real(BOXING)
    srm, trm = roles.detect(src.skeleton), roles.detect(box.skeleton)
    base = rt.retarget(src, box.skeleton)
    same = rt.retarget(src, box.skeleton, (srm, trm))
    assert np.allclose(same.rotations, base.rotations)
    # dropping the source's toes leaves the target's toes rigid on the foot
    no_toes = rt.retarget(src, box.skeleton, source_roles={"toe_l": None, "toe_r": None})
    toes = box.skeleton.index("LeftToes")
    assert np.allclose(no_toes.rotations[:, toes], [1, 0, 0, 0])
    assert not np.allclose(base.rotations[:, toes], [1, 0, 0, 0])
    with pytest.raises(TypeError):
        rt.retarget(src, box.skeleton, (srm, trm), source_roles=srm)
    with pytest.raises(KeyError, match="Nope"):
        rt.retarget(src, box.skeleton, target_roles={"head": "Nope"})


def test_target_without_legs_or_pelvis_is_refused():
    src = real(CMU)
    stick = Skeleton(["a", "b"], [-1, 0], [[0, 0, 0], [0, 1, 0]])
    with pytest.raises(ValueError, match="pelvis"):
        rt.retarget(src, stick)


def test_leg_length():
    box = real(BOXING).skeleton
    assert rt.leg_length(box) == pytest.approx(42.22 + 43.43 + np.hypot(6.5, 15.0), abs=0.02)
    bandai = real("bandai/bandai_d2_walk_normal.bvh").skeleton
    # the sideways rest does not matter: lengths are summed along the bones
    assert rt.leg_length(bandai) == pytest.approx(np.mean([39.08 + 40.99 + 11.75, 39.08 + 40.99 + 11.75]), abs=0.05)


def test_rest_is_upright():
    assert rt.rest_is_upright(real(CMU).skeleton)
    assert rt.rest_is_upright(real(BOXING).skeleton)
    assert rt.rest_is_upright(rigify())
    assert not rt.rest_is_upright(real("bandai/bandai_d2_walk_normal.bvh").skeleton)
