"""painanim.roles: bone roles from rig-map data files and the generic guess; body regions.

Real skeletons come from tests/data (CMU, Bandai Namco, Motion Analysis/assimp, LaFAN1).
The other rig families are tiny synthetic skeletons built here with each family's joint
names and typical extras (Mixamo's HeadTop_End and fingers, Rigify's twist, face,
breast and pelvis bones, CMU-style zero-length connectors, 100STYLE's five-bone
spine).  The builders are shared with test_retarget.
"""

from __future__ import annotations

import numpy as np
import pytest
from clips import MOCAP  # test_retarget imports real from here
from clips import read_clip as real

from painanim import quat, roles
from painanim.motion import Skeleton

REAL = sorted(MOCAP.glob("*/*.bvh"))

# -- synthetic skeletons ----------------------------------------------------------------------------------
def build(spec, position_channels=()):
    """Skeleton from ``(name, parent name or None, head position[, End Site tip])`` rows."""
    names = [s[0] for s in spec]
    index = {n: i for i, n in enumerate(names)}
    heads = np.array([s[2] for s in spec], float)
    parents = np.array([-1 if s[1] is None else index[s[1]] for s in spec])
    offsets = np.array([heads[i] - (heads[parents[i]] if parents[i] >= 0 else 0.0) for i in range(len(spec))])
    ends = np.full((len(spec), 3), np.nan)
    for i, s in enumerate(spec):
        if len(s) > 3 and s[3] is not None:
            ends[i] = np.asarray(s[3], float) - heads[i]
    pc = np.array([i == 0 or n in position_channels for i, n in enumerate(names)])
    return Skeleton(names, parents, offsets, ends, position_channels=pc)


def humanoid(names, spine=("spine_lower", "spine_mid"), extra_spine=(), clavicles=True, toes=True,
             extras=(), hip_connectors=None, arm_drop_deg=0.0):
    """A T-pose (or A-pose) humanoid, Y up, cm, facing +Z, left = +X.

    ``names`` maps role -> joint name; ``spine`` lists the spine roles present between
    pelvis and chest; ``extra_spine`` adds unnamed-role spine joints after them;
    ``hip_connectors`` = (left, right) zero-length joints between pelvis and thighs;
    ``extras`` are extra rows appended as given.
    """
    a = np.radians(arm_drop_deg)
    rows = [(names["pelvis"], None, (0.0, 100.0, 0.0))]
    parent = names["pelvis"]
    chain = [names[r] for r in spine] + list(extra_spine)
    for k, n in enumerate(chain):
        rows.append((n, parent, (0.0, 100.0 + 35.0 * (k + 1) / (len(chain) + 1), 0.0)))
        parent = n
    rows.append((names["chest"], parent, (0.0, 135.0, 0.0)))
    if "neck" in names:
        rows.append((names["neck"], names["chest"], (0.0, 150.0, 0.0)))
        rows.append((names["head"], names["neck"], (0.0, 160.0, 1.0), (0.0, 178.0, 1.0)))
    else:
        rows.append((names["head"], names["chest"], (0.0, 150.0, 0.0), (0.0, 178.0, 1.0)))
    for s, x in (("l", 1.0), ("r", -1.0)):
        d = np.array([x * np.cos(a), -np.sin(a), 0.0])
        sh = np.array([17.0 * x, 145.0, 0.0])
        arm_parent = names["chest"]
        if clavicles:
            rows.append((names[f"clavicle_{s}"], names["chest"], (3.0 * x, 146.0, 0.0)))
            arm_parent = names[f"clavicle_{s}"]
        rows += [(names[f"upper_arm_{s}"], arm_parent, sh),
                 (names[f"forearm_{s}"], names[f"upper_arm_{s}"], sh + 28 * d),
                 (names[f"hand_{s}"], names[f"forearm_{s}"], sh + 53 * d, sh + 71 * d)]
        leg_parent = names["pelvis"]
        if hip_connectors:
            con = hip_connectors[0 if s == "l" else 1]
            rows.append((con, names["pelvis"], (0.0, 100.0, 0.0)))
            leg_parent = con
        rows += [(names[f"thigh_{s}"], leg_parent, (9.0 * x, 95.0, 0.0)),
                 (names[f"shin_{s}"], names[f"thigh_{s}"], (9.0 * x, 52.0, 1.0)),
                 (names[f"foot_{s}"], names[f"shin_{s}"], (9.0 * x, 9.0, -2.0), None if toes else (9.0 * x, 1.0, 14.0))]
        if toes:
            rows.append((names[f"toe_{s}"], names[f"foot_{s}"], (9.0 * x, 2.0, 11.0), (9.0 * x, 2.0, 17.0)))
    rows += list(extras)
    # parents must come before children: order rows by depth-first from the root
    order, kids = [], {}
    for r in rows:
        kids.setdefault(r[1], []).append(r)
    stack = list(reversed(kids[None]))
    while stack:
        r = stack.pop()
        order.append(r)
        stack.extend(reversed(kids.get(r[0], [])))
    return build(order)


def sided(table):
    """role template -> name template with {S} (L/R), {s} (l/r), {Side} (Left/Right)."""
    out = {}
    for role, name in table.items():
        if role.endswith("_*"):
            for s, S, Side in (("l", "L", "Left"), ("r", "R", "Right")):
                out[role[:-1] + s] = name.format(s=s, S=S, Side=Side)
        else:
            out[role] = name
    return out


def mixamo_names(prefix="mixamorig:"):
    return {k: prefix + v for k, v in sided({
        "pelvis": "Hips", "spine_lower": "Spine", "spine_mid": "Spine1", "chest": "Spine2", "neck": "Neck",
        "head": "Head", "clavicle_*": "{Side}Shoulder", "upper_arm_*": "{Side}Arm", "forearm_*": "{Side}ForeArm",
        "hand_*": "{Side}Hand", "thigh_*": "{Side}UpLeg", "shin_*": "{Side}Leg", "foot_*": "{Side}Foot",
        "toe_*": "{Side}ToeBase"}).items()}


def mixamo(prefix="mixamorig:"):
    n = mixamo_names(prefix)
    extras = [(prefix + "HeadTop_End", n["head"], (0.0, 178.0, 1.0))]
    for s, x in (("Left", 1.0), ("Right", -1.0)):
        hand = n["hand_l" if s == "Left" else "hand_r"]
        extras += [(f"{prefix}{s}HandIndex1", hand, (72.0 * x, 145.0, 2.0)),
                   (f"{prefix}{s}HandIndex2", f"{prefix}{s}HandIndex1", (76.0 * x, 145.0, 2.0), (80.0 * x, 145.0, 2.0)),
                   (f"{prefix}{s}Toe_End", n["toe_l" if s == "Left" else "toe_r"], (9.0 * x, 2.0, 17.0))]
    return humanoid(n, extras=extras)


LAFAN1 = sided({"pelvis": "Hips", "spine_lower": "Spine", "spine_mid": "Spine1", "chest": "Spine2", "neck": "Neck",
                "head": "Head", "clavicle_*": "{Side}Shoulder", "upper_arm_*": "{Side}Arm",
                "forearm_*": "{Side}ForeArm", "hand_*": "{Side}Hand", "thigh_*": "{Side}UpLeg", "shin_*": "{Side}Leg",
                "foot_*": "{Side}Foot", "toe_*": "{Side}Toe"})
GAMES105 = sided({"pelvis": "RootJoint", "spine_lower": "pelvis_lowerback", "chest": "lowerback_torso",
                  "head": "torso_head", "clavicle_*": "{s}Torso_Clavicle", "upper_arm_*": "{s}Shoulder",
                  "forearm_*": "{s}Elbow", "hand_*": "{s}Wrist", "thigh_*": "{s}Hip", "shin_*": "{s}Knee",
                  "foot_*": "{s}Ankle", "toe_*": "{s}ToeJoint"})
STYLE100 = sided({"pelvis": "Hips", "spine_lower": "Chest", "spine_mid": "Chest2", "chest": "Chest4", "neck": "Neck",
                  "head": "Head", "clavicle_*": "{Side}Collar", "upper_arm_*": "{Side}Shoulder",
                  "forearm_*": "{Side}Elbow", "hand_*": "{Side}Wrist", "thigh_*": "{Side}Hip", "shin_*": "{Side}Knee",
                  "foot_*": "{Side}Ankle", "toe_*": "{Side}Toe"})
BIPED = sided({"pelvis": "Bip01 Pelvis", "spine_lower": "Bip01 Spine", "spine_mid": "Bip01 Spine1",
               "chest": "Bip01 Spine2", "neck": "Bip01 Neck", "head": "Bip01 Head",
               "clavicle_*": "Bip01 {S} Clavicle", "upper_arm_*": "Bip01 {S} UpperArm",
               "forearm_*": "Bip01 {S} Forearm", "hand_*": "Bip01 {S} Hand", "thigh_*": "Bip01 {S} Thigh",
               "shin_*": "Bip01 {S} Calf", "foot_*": "Bip01 {S} Foot", "toe_*": "Bip01 {S} Toe0"})


def rigify_spec(arm_drop_deg=45.0):
    """Rigify-like DEF bones (Y up, cm, facing +Z) with twist, face, breast, pelvis and
    finger bones; a ``root`` bone at the origin carries the position channels."""
    a = np.radians(arm_drop_deg)
    spec = [("root", None, (0, 0, 0)),
            ("DEF-spine", "root", (0, 100, -1)),
            ("DEF-spine.001", "DEF-spine", (0, 110, -1.5)),
            ("DEF-spine.002", "DEF-spine.001", (0, 122, -1.5)),
            ("DEF-spine.003", "DEF-spine.002", (0, 135, -1)),
            ("DEF-spine.004", "DEF-spine.003", (0, 150, -1.5)),
            ("DEF-spine.005", "DEF-spine.004", (0, 156, -0.5)),
            ("DEF-spine.006", "DEF-spine.005", (0, 162, 0)),
            ("DEF-jaw", "DEF-spine.006", (0, 163, 3), (0, 158, 9)),
            ("DEF-forehead.L", "DEF-spine.006", (3, 174, 9), (3, 170, 10)),
            ("DEF-forehead.R", "DEF-spine.006", (-3, 174, 9), (-3, 170, 10)),
            ("DEF-lid.T.L", "DEF-spine.006", (3, 171, 9), (3, 171, 10)),
            ("DEF-lid.T.R", "DEF-spine.006", (-3, 171, 9), (-3, 171, 10)),
            ("DEF-ear.L", "DEF-spine.006", (8, 170, 0), (9, 174, -1)),
            ("DEF-ear.R", "DEF-spine.006", (-8, 170, 0), (-9, 174, -1)),
            ("DEF-breast.L", "DEF-spine.003", (10, 132, 5), (10, 132, 14)),
            ("DEF-breast.R", "DEF-spine.003", (-10, 132, 5), (-10, 132, 14)),
            ("DEF-pelvis.L", "DEF-spine", (0, 100, -1), (12, 100, 9)),
            ("DEF-pelvis.R", "DEF-spine", (0, 100, -1), (-12, 100, 9))]
    for s, x in (("L", 1.0), ("R", -1.0)):
        sh = np.array([2 * x, 145, 2.0])
        ua = np.array([17 * x, 144, 0.0])
        d = np.array([x * np.cos(a), -np.sin(a), 0.0])
        el, wr = ua + 28 * d, ua + 53 * d
        spec += [(f"DEF-shoulder.{s}", "DEF-spine.003", sh),
                 (f"DEF-upper_arm.{s}", f"DEF-shoulder.{s}", ua),
                 (f"DEF-upper_arm.{s}.001", f"DEF-upper_arm.{s}", (ua + el) / 2),
                 (f"DEF-forearm.{s}", f"DEF-upper_arm.{s}.001", el),
                 (f"DEF-forearm.{s}.001", f"DEF-forearm.{s}", (el + wr) / 2),
                 (f"DEF-hand.{s}", f"DEF-forearm.{s}.001", wr),
                 (f"DEF-palm.01.{s}", f"DEF-hand.{s}", wr + 1 * d + (0, 0, 1.5)),
                 (f"DEF-f_index.01.{s}", f"DEF-palm.01.{s}", wr + 8 * d + (0, 0, 2)),
                 (f"DEF-f_index.02.{s}", f"DEF-f_index.01.{s}", wr + 12 * d + (0, 0, 2), wr + 15 * d + (0, 0, 2)),
                 (f"DEF-thumb.01.{s}", f"DEF-hand.{s}", wr + 2 * d + (0, -1, 3), wr + 6 * d + (0, -1, 6))]
        spec += [(f"DEF-thigh.{s}", "DEF-spine", (9 * x, 95, 0)),
                 (f"DEF-thigh.{s}.001", f"DEF-thigh.{s}", (9 * x, 73.5, 0.5)),
                 (f"DEF-shin.{s}", f"DEF-thigh.{s}.001", (9 * x, 52, 1.5)),
                 (f"DEF-shin.{s}.001", f"DEF-shin.{s}", (9 * x, 30.5, 0.5)),
                 (f"DEF-foot.{s}", f"DEF-shin.{s}.001", (9 * x, 9, -3)),
                 (f"DEF-toe.{s}", f"DEF-foot.{s}", (9 * x, 2, 10), (9 * x, 2, 16))]
    return spec


def rigify_like(arm_drop_deg=45.0):
    """The Rigify-like rig as a Blender armature is: Z up, metres, facing -Y (A-pose)."""
    def blender(p):
        p = np.asarray(p, float)
        return np.array([p[0], -p[2], p[1]]) * 0.01

    rows = [(s[0], s[1], blender(s[2])) + ((blender(s[3]),) if len(s) > 3 else ()) for s in rigify_spec(arm_drop_deg)]
    return build(rows)


def rolled(skel, seed=3):
    """The same rig with Blender's bone-local convention: every joint's frame has its Y
    axis along its bone and a random roll about it; offsets and End Sites are written
    in the parent's / own bone frame.  Its all-identity pose is then a tangle; the real
    rest pose is the returned local rotations.  Returns (skeleton, rest_local (J, 4),
    bone matrices (J, 3, 3))."""
    rng = np.random.default_rng(seed)
    J = len(skel)
    rest = skel.rest_positions()
    R = np.empty((J, 3, 3))
    for j in range(J):
        kids = skel.children(j)
        if not np.isnan(skel.end_sites[j]).any():
            tail = skel.end_sites[j]
        elif kids and np.linalg.norm(rest[kids[0]] - rest[j]) > 1e-9:
            tail = rest[kids[0]] - rest[j]
        else:
            tail = np.array([0.0, 0.0, 0.05])
        y = tail / np.linalg.norm(tail)
        ref = np.array([0.0, 0.0, 1.0]) if abs(y[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = np.cross(y, ref)
        x = quat.rotate(quat.from_axis_angle(y, rng.uniform(-np.pi, np.pi)), x / np.linalg.norm(x))
        R[j] = np.stack((x, y, np.cross(x, y)), axis=1)
    off, ends, local = skel.offsets.copy(), skel.end_sites.copy(), np.empty((J, 4))
    for j in range(J):
        p = skel.parents[j]
        if p >= 0:
            off[j] = R[p].T @ (rest[j] - rest[p])
            local[j] = quat.from_matrix(R[p].T @ R[j])
        else:
            local[j] = quat.from_matrix(R[j])
        if not np.isnan(ends[j]).any():
            ends[j] = R[j].T @ ends[j]
    out = Skeleton(list(skel.names), skel.parents.copy(), off, ends, position_channels=skel.position_channels.copy())
    return out, local, R


def anonymous(skel, rotate_deg=0.0):
    """``skel`` with names j00, j01 ... and the whole figure turned about its up axis (Y)."""
    q = quat.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(rotate_deg))
    return Skeleton([f"j{j:02d}" for j in range(len(skel))], skel.parents.copy(), quat.rotate(q, skel.offsets),
                    quat.rotate(q, skel.end_sites), position_channels=skel.position_channels.copy())


# -- real files -------------------------------------------------------------------------------------------------
EXPECTED_RIG = {"cmu": "cmu", "bandai": "bandai", "assimp": "assimp", "lafan1": "lafan1"}


def test_shared_clips_are_there():
    assert len(REAL) >= 9, f"expected the 9 clips under {MOCAP}"


@pytest.mark.parametrize("path", REAL, ids=lambda p: p.name)
def test_real_files_detect_their_rig_with_every_core_role(path):
    skel = real(path).skeleton
    rm = roles.detect(skel)
    assert rm.rig == EXPECTED_RIG[path.parent.name]
    assert rm.missing == []
    assert rm.guessed == []
    # every role joint exists, no joint has two roles, unmapped is the rest
    assert len(set(rm.roles.values())) == len(rm.roles)
    assert sorted(rm.unmapped + list(rm.roles.values())) == sorted(skel.names)
    assert rm.index("pelvis", skel) == skel.index(rm.joint_of("pelvis"))


def test_cmu_roles_and_unmapped_connectors():
    rm = roles.detect(real("cmu/cmu_131_01_start_walk_stop.bvh").skeleton)
    assert rm.variant == "cgspeed-3dsmax"
    assert rm.roles["thigh_l"] == "LeftHip" and rm.roles["shin_l"] == "LeftKnee"
    assert rm.roles["upper_arm_r"] == "RightShoulder" and rm.roles["clavicle_r"] == "RightCollar"
    assert (rm.roles["spine_lower"], rm.roles["spine_mid"], rm.roles["chest"]) == ("lowerback", "Chest", "Chest2")
    assert rm.roles["neck"] == "Neck" and rm.roles["toe_l"] == "LeftToe"
    assert set(rm.unmapped) == {"LHipJoint", "RHipJoint", "lowerneck", "lhand", "rhand", "LFingers", "RFingers",
                                "LThumb", "RThumb"}


def test_bandai_and_boxing_roles():
    b = roles.detect(real("bandai/bandai_d2_walk_normal.bvh").skeleton)
    assert b.unmapped == ["joint_Root"]
    assert (b.roles["pelvis"], b.roles["clavicle_l"], b.roles["forearm_r"], b.roles["toe_r"]) == (
        "Hips", "Shoulder_L", "LowerArm_R", "Toes_R")
    a = roles.detect(real("assimp/boxing_hit_stagger_fall_getup.bvh").skeleton)
    assert a.unmapped == []
    assert (a.roles["spine_lower"], a.roles["chest"], a.roles["toe_l"]) == ("Ab", "Chest", "LeftToes")


@pytest.mark.parametrize("path", REAL, ids=lambda p: p.name)
def test_generic_guess_agrees_with_the_maps_on_real_files(path):
    """The fallback alone, on the real skeletons, finds the same joints as the maps."""
    skel = real(path).skeleton
    rm = roles.detect(skel)
    guess = {r: skel.names[j] for r, j in roles.guess_roles(skel).items()}
    assert guess == rm.roles


@pytest.mark.parametrize("rel", ["cmu/cmu_131_01_start_walk_stop.bvh", "assimp/boxing_hit_stagger_fall_getup.bvh"])
@pytest.mark.parametrize("turn", [0.0, 90.0, 180.0])
def test_generic_guess_without_names_uses_geometry_for_sides(rel, turn):
    """Joint names j00..jNN: hierarchy and rest pose alone give every role and the
    sides, whichever way the figure faces."""
    skel = real(rel).skeleton
    expect = roles.detect(skel).roles
    anon = anonymous(skel, turn)
    rm = roles.detect(anon)
    assert rm.rig == "generic"
    got = {r: skel.names[int(n[1:])] for r, n in rm.roles.items()}
    assert got == expect


# -- synthetic rigs -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("prefix", ["mixamorig:", "mixamorig1:", "mixamorig_", "", "Armature|mixamorig:"])
def test_mixamo_with_any_prefix(prefix):
    skel = mixamo(prefix)
    rm = roles.detect(skel)
    assert rm.rig == "mixamo"
    assert rm.missing == []
    expect = mixamo_names(prefix)
    assert rm.roles == expect
    assert prefix + "HeadTop_End" in rm.unmapped and prefix + "LeftHandIndex1" in rm.unmapped


def test_rigify_deform_bones_with_twist_face_and_fingers():
    skel = rigify_like()
    rm = roles.detect(skel)
    assert rm.rig == "rigify" and rm.missing == []
    r = rm.roles
    assert r["pelvis"] == "DEF-spine" and r["chest"] == "DEF-spine.003"
    assert r["neck"] == "DEF-spine.004" and r["head"] == "DEF-spine.006"
    assert r["upper_arm_l"] == "DEF-upper_arm.L" and r["forearm_l"] == "DEF-forearm.L"
    assert r["thigh_r"] == "DEF-thigh.R" and r["shin_r"] == "DEF-shin.R" and r["toe_r"] == "DEF-toe.R"
    for helper in ("DEF-upper_arm.L.001", "DEF-thigh.R.001", "DEF-jaw", "DEF-ear.L", "DEF-breast.L",
                   "DEF-pelvis.R", "DEF-spine.005", "root"):
        assert helper in rm.unmapped
    # the generic guess alone walks over twist segments and face bones too
    guess = {k: skel.names[v] for k, v in roles.guess_roles(skel).items()}
    assert guess == r


def test_rigify_prefers_deform_bones_over_same_named_controls():
    """A generated rig also has control bones called like metarig bones ("spine",
    "chest", "head" ...); the DEF- bones win."""
    rows = rigify_spec()
    rows += [("torso", "root", (0, 100, -20)), ("hips", "torso", (0, 100, -21)), ("chest", "torso", (0, 135, -20)),
             ("head", "torso", (0, 162, -20)), ("spine", "torso", (0, 100, -22))]
    rm = roles.detect(build(rows))
    assert rm.rig == "rigify"
    assert (rm.roles["pelvis"], rm.roles["chest"], rm.roles["head"]) == ("DEF-spine", "DEF-spine.003", "DEF-spine.006")


@pytest.mark.parametrize("rig, names, kw", [
    ("lafan1", LAFAN1, {}),
    ("games105", GAMES105, dict(spine=("spine_lower",))),
    ("100style", STYLE100, dict(extra_spine=("Chest3",))),
])
def test_named_families(rig, names, kw):
    skel = humanoid(names, **kw)
    rm = roles.detect(skel)
    assert rm.rig == rig
    assert rm.roles == names
    assert rm.missing == []


def test_lafan1_and_mixamo_without_prefix_are_told_apart():
    assert roles.detect(humanoid(LAFAN1)).rig == "lafan1"
    assert roles.detect(mixamo("")).rig == "mixamo"


def test_unknown_naming_is_left_to_the_generic_guess():
    """3ds Max Biped names (no map for them) with zero-length hip connectors, helper
    end joints and twist joints: words and hierarchy find every role."""
    extras = []
    for S, x in (("L", 1.0), ("R", -1.0)):
        extras += [(f"Bip01 {S} ForeTwist", BIPED[f"forearm_{S.lower()}"], (30.0 * x, 145.0, 0.0)),
                   (f"Bip01 {S} Toe0Nub", BIPED[f"toe_{S.lower()}"], (9.0 * x, 2.0, 17.0))]
    extras.append(("Bip01 HeadNub", BIPED["head"], (0.0, 178.0, 1.0)))
    skel = humanoid(BIPED, extras=extras, hip_connectors=("Bip01 L HipHelper", "Bip01 R HipHelper"))
    rm = roles.detect(skel)
    assert rm.rig == "generic"
    assert rm.roles == BIPED
    assert {"Bip01 L ForeTwist", "Bip01 HeadNub", "Bip01 R Toe0Nub", "Bip01 L HipHelper"} <= set(rm.unmapped)


UNREAL = sided({"pelvis": "pelvis", "spine_lower": "spine_01", "spine_mid": "spine_02", "chest": "spine_03",
                "neck": "neck_01", "head": "head", "clavicle_*": "clavicle_{s}", "upper_arm_*": "upperarm_{s}",
                "forearm_*": "lowerarm_{s}", "hand_*": "hand_{s}", "thigh_*": "thigh_{s}", "shin_*": "calf_{s}",
                "foot_*": "foot_{s}", "toe_*": "ball_{s}"})


def unreal_like():
    """An Unreal-mannequin-like rig: a root on the floor above the pelvis, twist bones
    hanging beside the arm and leg bones, and IK helper chains from the root out to the
    hands and feet (long branches that are not limbs)."""
    body = humanoid(UNREAL)
    rest = body.rest_positions()
    rows = [("root", None, (0.0, 0.0, 0.0))]
    rows += [(n, "root" if p < 0 else body.names[p], rest[j]) + (() if np.isnan(body.end_sites[j]).any()
             else (rest[j] + body.end_sites[j],)) for j, (n, p) in enumerate(zip(body.names, body.parents))]
    at = {n: rest[j] for j, n in enumerate(body.names)}
    for s, x in (("l", 1.0), ("r", -1.0)):
        rows += [(f"upperarm_twist_01_{s}", f"upperarm_{s}", at[f"upperarm_{s}"] + (10 * x, 0, 0)),
                 (f"lowerarm_twist_01_{s}", f"lowerarm_{s}", at[f"lowerarm_{s}"] + (12 * x, 0, 0)),
                 (f"thigh_twist_01_{s}", f"thigh_{s}", at[f"thigh_{s}"] + (0, -20, 0)),
                 (f"index_01_{s}", f"hand_{s}", at[f"hand_{s}"] + (8 * x, 0, 0), at[f"hand_{s}"] + (14 * x, 0, 0))]
    rows += [("ik_foot_root", "root", (0.0, 0.0, 0.0)), ("ik_foot_l", "ik_foot_root", at["foot_l"]),
             ("ik_foot_r", "ik_foot_root", at["foot_r"]), ("ik_hand_root", "root", (0.0, 0.0, 0.0)),
             ("ik_hand_gun", "ik_hand_root", at["hand_r"]), ("ik_hand_r", "ik_hand_gun", at["hand_r"]),
             ("ik_hand_l", "ik_hand_gun", at["hand_l"])]
    return build(rows)


def test_unreal_like_rig_with_ik_helpers_is_guessed():
    skel = unreal_like()
    rm = roles.detect(skel)
    # "hand_l", "foot_l", "head" also read as Bandai names; a map that only matches a
    # few core roles gives way to the structural guess
    assert rm.rig == "generic"
    assert rm.roles == UNREAL
    assert {"root", "ik_hand_gun", "ik_foot_l", "upperarm_twist_01_l", "index_01_r"} <= set(rm.unmapped)
    reg = roles.body_regions(skel)
    _check_partition(skel, reg)
    assert {"root", "ik_foot_root", "ik_hand_gun", "pelvis"} <= _members(skel, reg["lower"])


def test_partial_map_is_completed_by_the_generic_guess():
    """A CMU-named skeleton whose hands were renamed: the map keeps the rig name and the
    guess fills the two hands."""
    skel = real("cmu/cmu_131_01_start_walk_stop.bvh").skeleton
    names = [{"LeftWrist": "L_palm_base", "RightWrist": "R_palm_base"}.get(n, n) for n in skel.names]
    odd = Skeleton(names, skel.parents, skel.offsets, skel.end_sites)
    rm = roles.detect(odd)
    assert rm.rig == "cmu" and rm.missing == []
    assert sorted(rm.guessed) == ["hand_l", "hand_r"]
    assert (rm.roles["hand_l"], rm.roles["hand_r"]) == ("L_palm_base", "R_palm_base")


def test_detect_does_not_mutate():
    skel = rigify_like()
    before = (list(skel.names), skel.parents.copy(), skel.offsets.copy(), skel.end_sites.copy())
    roles.detect(skel, overrides={"head": "DEF-spine.005"})
    roles.body_regions(skel)
    assert skel.names == before[0]
    assert np.array_equal(skel.parents, before[1]) and np.array_equal(skel.offsets, before[2])
    assert np.array_equal(skel.end_sites, before[3], equal_nan=True)


# -- overrides ----------------------------------------------------------------------------------------------------
def test_overrides_set_move_and_clear_roles():
    skel = real("cmu/cmu_131_01_start_walk_stop.bvh").skeleton
    rm = roles.detect(skel, overrides={"neck": "lowerneck", "hand_l": "lhand", "toe_r": None})
    assert rm.roles["neck"] == "lowerneck" and rm.roles["hand_l"] == "lhand"
    assert "toe_r" not in rm.roles and "RightToe" in rm.unmapped
    assert "LeftWrist" in rm.unmapped and "lhand" not in rm.unmapped
    assert sorted(rm.overridden) == ["hand_l", "neck", "toe_r"]
    # a joint holds one role: giving Chest2 (the chest) to spine_mid clears chest
    rm2 = roles.detect(skel, overrides={"spine_mid": "Chest2"})
    assert rm2.roles["spine_mid"] == "Chest2" and "chest" not in rm2.roles and "chest" in rm2.missing


def test_override_naming_a_missing_joint_raises_keyerror_naming_it():
    skel = real("cmu/cmu_131_01_start_walk_stop.bvh").skeleton
    with pytest.raises(KeyError, match="NoSuchBone"):
        roles.detect(skel, overrides={"head": "NoSuchBone"})
    with pytest.raises(ValueError, match="elbow"):
        roles.detect(skel, overrides={"elbow": "LeftElbow"})


def test_rolemap_accessors():
    skel = real("bandai/bandai_d2_walk_normal.bvh").skeleton
    rm = roles.detect(skel)
    assert rm.joint_of("hand_r") == "Hand_R"
    assert rm.index("hand_r", skel) == skel.index("Hand_R")
    assert rm.joint_of("spine_mid") is None and rm.index("spine_mid", skel) is None
    assert rm.role_of("Toes_L") == "toe_l" and rm.role_of("joint_Root") is None
    with pytest.raises(ValueError):
        rm.joint_of("tail")


def test_rig_maps_are_data_files_one_per_family():
    files = sorted(p.stem for p in roles.RIGMAP_DIR.iterdir())
    assert files == sorted(["cmu", "bandai", "assimp", "mixamo", "rigify", "lafan1", "games105", "100style",
                           "character_creator"])
    assert {m["rig"] for m in roles.rig_maps()} == set(files)
    for m in roles.rig_maps():
        for v in m["variants"]:
            assert set(v["roles"]) <= set(roles.ROLES)


def test_name_helpers():
    assert roles.normalize_name("mixamorig:LeftUpLeg") == "leftupleg"
    assert roles.normalize_name("Armature|DEF-upper_arm.L.001") == "defupperarml001"
    for n, side in (("LeftUpLeg", 1), ("thigh.R", -1), ("lHip", 1), ("UpperArm_L", 1), ("Bip01 R Calf", -1),
                    ("rhand", -1), ("LHipJoint", 1), ("Hips", 0), ("Chest2", 0), ("RightToe", -1)):
        assert roles.name_side(n) == side, n
    assert roles.is_helper_name("LeftForeArmTwist") and roles.is_helper_name("HeadTop_End")
    assert not roles.is_helper_name("LeftForeArm")


# -- body regions ----------------------------------------------------------------------------------------------------
def _members(skel, w):
    return {n for n, x in zip(skel.names, w) if x}


def _check_partition(skel, reg):
    assert set(reg) == set(roles.REGION_NAMES)
    for k, w in reg.items():
        assert w.shape == (len(skel),) and set(np.unique(w)) <= {0.0, 1.0}, k
    assert np.array_equal(reg["lower"] + reg["upper"], np.ones(len(skel)))
    assert np.array_equal(reg["whole"], np.ones(len(skel)))
    for part in ("left_arm", "right_arm", "head_neck", "spine"):
        assert np.all(reg[part] <= reg["upper"]), part
    for part in ("left_leg", "right_leg"):
        assert np.all(reg[part] <= reg["lower"]), part
    # arms, head/neck and spine split the upper body
    assert np.array_equal(reg["left_arm"] + reg["right_arm"] + reg["head_neck"] + reg["spine"], reg["upper"])


@pytest.mark.parametrize("path", REAL, ids=lambda p: p.name)
def test_body_regions_partition_real_skeletons(path):
    skel = real(path).skeleton
    reg = roles.body_regions(skel)
    _check_partition(skel, reg)
    rm = roles.detect(skel)
    lower = _members(skel, reg["lower"])
    assert rm.roles["pelvis"] in lower and rm.roles["foot_l"] in lower and rm.roles["toe_r"] in lower
    assert rm.roles["chest"] in _members(skel, reg["spine"])
    assert rm.roles["hand_r"] in _members(skel, reg["right_arm"])
    assert rm.roles["head"] in _members(skel, reg["head_neck"])


def test_body_regions_cmu_connectors_and_fingers():
    skel = real("cmu/cmu_131_01_start_walk_stop.bvh").skeleton
    reg = roles.body_regions(skel)
    assert _members(skel, reg["left_leg"]) == {"LHipJoint", "LeftHip", "LeftKnee", "LeftAnkle", "LeftToe"}
    assert _members(skel, reg["lower"]) == {"Hips"} | _members(skel, reg["left_leg"]) | _members(skel, reg["right_leg"])
    assert _members(skel, reg["right_arm"]) == {"RightCollar", "RightShoulder", "RightElbow", "RightWrist", "rhand",
                                                "RFingers", "RThumb"}
    assert _members(skel, reg["head_neck"]) == {"lowerneck", "Neck", "Head"}
    assert _members(skel, reg["spine"]) == {"lowerback", "Chest", "Chest2"}


def test_body_regions_bandai_root_is_lower():
    skel = real("bandai/bandai_d2_walk_normal.bvh").skeleton
    reg = roles.body_regions(skel)
    assert {"joint_Root", "Hips"} <= _members(skel, reg["lower"])
    assert _members(skel, reg["left_arm"]) == {"Shoulder_L", "UpperArm_L", "LowerArm_L", "Hand_L"}


def test_body_regions_rigify_face_fingers_helpers():
    skel = rigify_like()
    reg = roles.body_regions(skel)
    _check_partition(skel, reg)
    lower, hn = _members(skel, reg["lower"]), _members(skel, reg["head_neck"])
    assert {"root", "DEF-spine", "DEF-pelvis.L", "DEF-pelvis.R", "DEF-thigh.L.001", "DEF-toe.R"} <= lower
    assert {"DEF-spine.004", "DEF-spine.005", "DEF-spine.006", "DEF-jaw", "DEF-ear.R"} <= hn
    expected = {"DEF-f_index.02.L", "DEF-thumb.01.L", "DEF-upper_arm.L.001", "DEF-shoulder.L"}
    assert expected <= _members(skel, reg["left_arm"])
    assert {"DEF-breast.L", "DEF-spine.001", "DEF-spine.003"} <= _members(skel, reg["spine"])


def test_body_regions_take_a_given_rolemap():
    skel = real("cmu/cmu_131_01_start_walk_stop.bvh").skeleton
    rm = roles.detect(skel, overrides={"neck": "lowerneck"})
    reg = roles.body_regions(skel, rm)
    _check_partition(skel, reg)
    assert _members(skel, reg["head_neck"]) == {"lowerneck", "Neck", "Head"}
