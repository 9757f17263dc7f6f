"""The mannequin (operators/mannequin.py) on real armatures, and the previews that show it."""

import numpy as np
import pytest
from conftest import SAMPLES

from painanim import anatomy, roles

REACTION = SAMPLES / "reaction_boxing_hit_fall_getup.bvh"


def _armature(bl):
    bi = bl.sub("operators.bvh_import")
    ob, _ = bi.load(bl.bpy.context, str(REACTION), rotation_mode="QUATERNION", report=lambda *a: None)
    return ob


def _group_coords(body, coords, bone):
    vg = body.vertex_groups[bone]
    idx = [v.index for v in body.data.vertices if any(g.group == vg.index for g in v.groups)]
    return coords[idx]


def _coords(bl, body, evaluated=False):
    if evaluated:
        dg = bl.bpy.context.evaluated_depsgraph_get()
        ev = body.evaluated_get(dg)
        me = ev.to_mesh()
        out = np.array([v.co for v in me.vertices])
        ev.to_mesh_clear()
        return out
    return np.array([v.co for v in body.data.vertices])


def _figure(bl, ob):
    rig = bl.sub("operators.rig").rig_from_armature(ob)
    rm = roles.detect(rig.skeleton)
    return rig.skeleton, rm


def test_mannequin_is_a_person_on_the_bones(bl):
    mq = bl.sub("operators.mannequin")
    ob = _armature(bl)
    body = mq.build(bl.bpy.context, ob)
    assert body.parent == ob and mq.find(ob) == body
    mods = [m for m in body.modifiers if m.type == "ARMATURE"]
    assert len(mods) == 1 and mods[0].object == ob
    groups = {g.name for g in body.vertex_groups}
    sk, rm = _figure(bl, ob)
    for role in ("pelvis", "chest", "neck", "head", "upper_arm_l", "forearm_r", "hand_l", "hand_r",
                 "thigh_l", "shin_r", "foot_l", "toe_r"):
        assert rm.joint_of(role) in groups, role
    assert groups <= {b.name for b in ob.data.bones}
    assert [m.name.rsplit(" ", 1)[-1] for m in body.data.materials] == ["body", "head", "hand"]
    # Every vertex belongs to exactly one bone with weight 1 (rigid parts).
    assert all(len(v.groups) == 1 and v.groups[0].weight == 1.0 for v in body.data.vertices)
    co = _coords(bl, body)
    height = anatomy.body_height(sk, rm)
    extent = np.ptp(co, axis=0)
    # Rest pose (a T-pose, up +Z): from the soles to the top of the head is the body height.
    assert extent[2] == pytest.approx(height, rel=0.05)
    chest = _group_coords(body, co, rm.joint_of("chest"))
    arm = _group_coords(body, co, rm.joint_of("upper_arm_l"))
    thigh = _group_coords(body, co, rm.joint_of("thigh_l"))
    assert np.ptp(chest[:, 0]) > 0.3 * height / 1.7          # a chest about 35 cm across
    assert np.ptp(chest[:, 0]) > 3 * np.ptp(arm[:, 2])       # far wider than an arm is thick
    assert np.ptp(thigh[:, 1]) > np.ptp(arm[:, 1])           # thighs thicker than arms


def test_head_is_the_hand_stages_head(bl):
    """The back of the head is where the hand stage puts the impact point (a hand there
    touches the head, a hand further in is inside it)."""
    mq = bl.sub("operators.mannequin")
    ob = _armature(bl)
    body = mq.build(bl.bpy.context, ob)
    sk, rm = _figure(bl, ob)
    head = rm.joint_of("head")
    r = anatomy.head_radius(sk, None, rm)
    assert 0.08 < r < 0.12                                     # a real head: 16-24 cm front to back
    forward, _, up = anatomy.rest_axes(sk, rm)
    joint = np.array(ob.data.bones[head].head_local)
    impact = joint + anatomy.default_impact_point(sk, None, None, rm)
    pts = _group_coords(body, _coords(bl, body), head)
    back = pts[np.argmin((pts - joint) @ forward)]
    assert np.linalg.norm(back - impact) < 0.02 * r
    centre = joint + r * up
    assert np.max(np.linalg.norm(pts - centre, axis=1)) < 1.4 * r   # the nose included


def test_mannequin_follows_the_pose(bl):
    bpy = bl.bpy
    mq = bl.sub("operators.mannequin")
    ob = _armature(bl)
    ob.animation_data_clear()
    body = mq.build(bpy.context, ob)
    _, rm = _figure(bl, ob)
    head, foot = rm.joint_of("head"), rm.joint_of("foot_l")
    before = _coords(bl, body, evaluated=True)
    pb = ob.pose.bones[head]
    pb.rotation_mode = "QUATERNION"
    pb.rotation_quaternion = (np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0)   # 90 degrees about X
    bpy.context.view_layer.update()
    after = _coords(bl, body, evaluated=True)
    moved = np.linalg.norm(after - before, axis=1)
    assert _group_coords(body, moved, head).max() > 0.1                   # the head turned
    assert _group_coords(body, moved, foot).max() < 1e-6                  # the foot did not
    # The head moved rigidly: distances between its vertices kept.
    a, b = _group_coords(body, before, head), _group_coords(body, after, head)
    assert np.allclose(np.linalg.norm(a - a[0], axis=1), np.linalg.norm(b - b[0], axis=1), atol=1e-5)


def test_add_and_remove_operators(bl, capfd):
    bpy = bl.bpy
    ob = _armature(bl)
    mine = bpy.data.objects.new("my mesh", bpy.data.meshes.new("my mesh"))
    bpy.context.scene.collection.objects.link(mine)
    mine.parent = ob
    bpy.context.view_layer.objects.active = ob
    counts = (len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.materials))
    assert bpy.ops.painanim.add_mannequin() == {"FINISHED"}
    assert bpy.ops.painanim.add_mannequin() == {"FINISHED"}        # replaces, never doubles
    made = [o for o in bpy.data.objects if o.get("painanim_mannequin") is not None]
    assert len(made) == 1 and made[0].name == f"{ob.name} Mannequin"
    assert len(bpy.data.materials) == counts[2] + 3
    assert "Info: Added" in capfd.readouterr().out
    bpy.context.view_layer.objects.active = made[0]                  # works from the mannequin too
    assert bpy.ops.painanim.remove_mannequin() == {"FINISHED"}
    assert (len(bpy.data.objects), len(bpy.data.meshes), len(bpy.data.materials)) == counts
    assert bpy.data.objects.get("my mesh") is mine
    bpy.context.view_layer.objects.active = ob
    assert not bpy.ops.painanim.remove_mannequin.poll()
    bpy.context.view_layer.objects.active = mine
    assert not bpy.ops.painanim.add_mannequin.poll()


def test_rig_without_body_roles_gets_a_capsule_per_bone(bl):
    bpy = bl.bpy
    arm = bpy.data.armatures.new("chain")
    ob = bpy.data.objects.new("chain", arm)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    bpy.ops.object.mode_set(mode="EDIT")
    parent = None
    for i in range(3):
        eb = arm.edit_bones.new(f"b{i}")
        eb.head, eb.tail = (0, 0, i * 0.5), (0, 0, (i + 1) * 0.5)
        eb.parent = parent
        parent = eb
    bpy.ops.object.mode_set(mode="OBJECT")
    body = bl.sub("operators.mannequin").build(bpy.context, ob)
    assert sorted(g.name for g in body.vertex_groups) == ["b0", "b1", "b2"]
    co = _coords(bl, body)
    assert co[:, 2].min() < 0.0 and co[:, 2].max() > 1.5


def test_rigify_meta_rig_gets_a_head_and_hands(bl):
    import addon_utils

    bpy = bl.bpy
    was_on = addon_utils.check("rigify")[1]
    addon_utils.enable("rigify", default_set=True)
    try:
        bpy.ops.object.armature_human_metarig_add()
        ob = bpy.context.active_object
        body = bl.sub("operators.mannequin").build(bpy.context, ob)
    finally:
        if not was_on:                   # bpy 4.5 hangs at exit with an add-on's classes registered
            addon_utils.disable("rigify", default_set=True)
    groups = {g.name for g in body.vertex_groups}
    assert {"spine.006", "hand.L", "hand.R", "foot.L", "shin.R"} <= groups, groups
    co = _coords(bl, body)
    assert np.ptp(co[:, 2]) == pytest.approx(np.ptp([b.head_local[2] for b in ob.data.bones] +
                                                     [b.tail_local[2] for b in ob.data.bones]), rel=0.1)


def _counts(bpy):
    return {k: len(getattr(bpy.data, k)) for k in ("objects", "meshes", "materials", "cameras", "curves")}


def _tones(bpy, path):
    """Share of pixels in the mannequin's skin tones (red over blue) and body tone (blue over red)."""
    img = bpy.data.images.load(str(path))
    px = np.empty(img.size[0] * img.size[1] * 4, dtype=np.float32)
    img.pixels.foreach_get(px)
    bpy.data.images.remove(img)
    rgb = px.reshape(-1, 4)[:, :3]
    return float(np.mean(rgb[:, 0] > rgb[:, 2] + 0.12)), float(np.mean(rgb[:, 2] > rgb[:, 0] + 0.04))


def test_contact_sheet_shows_the_mannequin_and_leaves_the_file_alone(bl, tmp_path):
    bpy = bl.bpy
    pv = bl.sub("operators.preview")
    ob = _armature(bl)
    before = _counts(bpy)
    sheet = pv.contact_sheet(bpy.context, ob, tmp_path / "s.png", [1, 600], ["a", "b"], columns=2,
                             width=240, height=135)
    skin, cloth = _tones(bpy, sheet)
    assert 0.0005 < skin < 0.05 and 0.01 < cloth < 0.3, (skin, cloth)
    assert _counts(bpy) == before
    # A mannequin the user added is used as it is and kept.
    mine = bl.sub("operators.mannequin").build(bpy.context, ob)
    kept = _counts(bpy)
    pv.contact_sheet(bpy.context, ob, tmp_path / "t.png", [1], ["a"], columns=1, width=240, height=135)
    assert _counts(bpy) == kept and bpy.data.objects.get(mine.name) == mine
    skin2, cloth2 = _tones(bpy, tmp_path / "t.png")
    assert skin2 > 0.0005 and cloth2 > 0.01


def test_preview_movie_renders_and_leaves_the_file_alone(bl, tmp_path):
    bpy = bl.bpy
    pv = bl.sub("operators.preview")
    ob = _armature(bl)
    before = _counts(bpy)
    movie = pv.render_movie(bpy.context, ob, tmp_path / "m.mp4", frame_start=1, frame_end=3)
    assert movie.is_file() and movie.read_bytes()[4:8] == b"ftyp"
    assert _counts(bpy) == before
