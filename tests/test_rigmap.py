"""The bone map in the sidebar: every role with the bone it uses (none greyed), the face
and fingers summed up in one line, editable, and saved as a rig map that the next
import onto a rig with those bone names finds; the import's note about unmatched bones
is one line."""

import dataclasses
import json
from types import SimpleNamespace

import pytest
from conftest import SAMPLES
from recording_layout import RecordingLayout


@pytest.fixture
def user_maps(bl, tmp_path, monkeypatch):
    """Saved rig maps go to a folder of this test's own, forgotten afterwards."""
    rigmap = bl.sub("operators.rigmap")
    monkeypatch.setenv(rigmap.ENV_DIR, str(tmp_path))
    yield tmp_path
    for f in tmp_path.glob("*.json"):
        f.unlink()
    bl.sub("painanim.roles").add_rigmap_dir(tmp_path)   # forget what was read from there
    rigmap._DETECTED.clear()


@pytest.fixture
def metarig(bl):
    """Rigify's human meta-rig as the active object; Rigify is disabled again afterwards
    (bpy 4.5 hangs at exit while an add-on's classes are registered)."""
    import addon_utils

    addon_utils.enable("rigify", default_set=True)
    try:
        assert bl.bpy.ops.object.armature_human_metarig_add() == {"FINISHED"}
        yield bl.bpy.context.view_layer.objects.active
    finally:
        addon_utils.disable("rigify", default_set=True)


def _draw(bl):
    bpy = bl.bpy
    layout = RecordingLayout(bpy)
    bl.sub("panels.sidebar").PAINANIM_PT_bones.draw(SimpleNamespace(layout=layout), bpy.context)
    return layout


def _demo(bl):
    bpy = bl.bpy
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    return bpy.context.view_layer.objects.active


def test_the_table_lists_every_role_and_sums_up_the_face_and_fingers(bl, metarig):
    roles = bl.sub("painanim.roles")
    rigmap = bl.sub("operators.rigmap")
    layout = _draw(bl)
    labels = layout.labels()
    assert "Found with the rigify map" in labels
    for role in roles.ROLES:
        assert rigmap.role_title(role) in labels
    assert all(len(rigmap.role_title(r)) <= bl.sub("panels.sidebar").LABEL_FIT for r in roles.ROLES)
    assert "spine.006" in labels and "upper_arm.L" in labels   # head, left upper arm
    face = [t for t in labels if "face and finger" in t]
    assert len(face) == 1 and face[0].endswith("face and finger bones not used")
    assert int(face[0].split()[0]) > 100
    others = [t for t in labels if t.startswith(tuple("0123456789")) and "other bone" in t]
    assert len(others) <= 1 and all(t.endswith("not used") and len(t) < 30 for t in others)
    assert {"painanim.edit_bone_map", "painanim.save_rig_map"} <= {n for k, _, n in layout.log if k == "operator"}


def test_unmatched_roles_show_none_and_editing_gives_one_bone_field_per_role(bl):
    bpy = bl.bpy
    roles = bl.sub("painanim.roles")
    ob = _demo(bl)
    labels = _draw(bl).labels()
    assert labels.count("none") == 1   # the demo rig has no middle spine bone
    assert bpy.ops.painanim.edit_bone_map() == {"FINISHED"}
    rows = ob.data.painanim_bones.roles
    assert [r.role for r in rows] == list(roles.ROLES)
    assert {r.role: r.bone for r in rows}["spine_mid"] == "" and {r.role: r.bone for r in rows}["head"] == "Head"
    layout = _draw(bl)
    assert [n for k, _, n in layout.log if k == "prop_search"] == ["bone"] * len(roles.ROLES)
    assert "Edited (22 roles)" in layout.labels()


def test_a_saved_map_is_found_by_the_next_import_onto_those_bone_names(bl, user_maps, capfd):
    bpy = bl.bpy
    rigmap = bl.sub("operators.rigmap")
    ob = _demo(bl)
    assert bpy.ops.painanim.edit_bone_map() == {"FINISHED"}
    rows = {r.role: r for r in ob.data.painanim_bones.roles}
    rows["spine_lower"].bone, rows["spine_mid"].bone = "", "Ab"   # the artist's reading of the rig
    assert bpy.ops.painanim.save_rig_map(name="My Demo Rig") == {"FINISHED"}
    saved = user_maps / "my_demo_rig.json"
    data = json.loads(saved.read_text())
    assert data["user"] is True and data["variants"][0]["roles"]["spine_mid"] == ["Ab"]
    assert "spine_lower" not in data["variants"][0]["roles"]
    # A new file, a new armature with the same bone names: the import finds the map.
    bpy.ops.wm.read_homefile(use_empty=True)
    capfd.readouterr()
    ob = _demo(bl)
    out = capfd.readouterr().out
    assert "PainAnim Demo the user_my_demo_rig map" in out
    _skel, rm = rigmap.detected(ob)
    assert rm.rig == "user_my_demo_rig" and rm.roles["spine_mid"] == "Ab" and "spine_lower" not in rm.roles
    assert "Found with the user_my_demo_rig map" in _draw(bl).labels()
    # Other rigs keep their maps: the CMU walk's skeleton, and this rig with other names.
    roles = bl.sub("painanim.roles")
    walk = bl.sub("painanim.bvh").read(SAMPLES / "walk_cmu_131_01.bvh").skeleton
    assert roles.detect(walk).rig == "cmu"
    skel = bl.sub("operators.rig").rig_from_armature(ob).skeleton
    assert roles.detect(dataclasses.replace(skel, names=["Char" + n for n in skel.names])).rig != rm.rig


def test_a_bone_with_two_roles_or_a_broken_map_file_is_refused_plainly(bl, user_maps, capfd):
    bpy = bl.bpy
    rigmap = bl.sub("operators.rigmap")
    roles = bl.sub("painanim.roles")
    ob = _demo(bl)
    assert bpy.ops.painanim.edit_bone_map() == {"FINISHED"}
    rows = {r.role: r for r in ob.data.painanim_bones.roles}
    rows["neck"].bone = "Head"
    with pytest.raises(RuntimeError, match="'Head' plays both Neck and Head"):
        bpy.ops.painanim.save_rig_map(name="twice")
    assert not list(user_maps.glob("*.json"))
    # A hand that is not below its forearm cannot hold: saved, and said so.
    rows["neck"].bone, rows["hand_l"].bone = "Neck", "RightWrist"
    rows["hand_r"].bone = ""
    capfd.readouterr()
    assert bpy.ops.painanim.save_rig_map(name="odd") == {"FINISHED"}
    assert "these roles do not hold" in capfd.readouterr().out and (user_maps / "odd.json").exists()
    (user_maps / "odd.json").unlink()
    (user_maps / "broken.json").write_text("{ not json")
    roles.add_rigmap_dir(user_maps)
    rigmap._DETECTED.clear()
    assert rigmap.detected(ob)[1].rig == "assimp"   # the shipped maps still work


def test_the_import_note_about_unmatched_bones_is_one_line(bl, metarig):
    rigmap = bl.sub("operators.rigmap")
    roles = bl.sub("painanim.roles")
    ob = metarig
    skel, rm = rigmap.detected(ob)
    face, others = rigmap.unused_bones(skel, rm.roles)
    level, text = rigmap.unmatched_report(skel, rm, face, ob.name, "walk")
    assert level == "INFO" and "\n" not in text and len(text) < 160
    assert text.startswith(f"{ob.name}: no match in walk for {len(face)} face and finger bones;")
    level, text = rigmap.unmatched_report(skel, rm, face + others[:1], ob.name, "walk")
    assert level == "WARNING" and f"1 other bone: {others[0]}" in text
    assert set(roles.ROLES) >= set(rm.roles)


def test_saved_maps_go_to_the_extensions_user_folder(bl, monkeypatch):
    """Without the environment variable, maps go where Blender keeps an extension's user
    files (kept across updates of the extension), inside this session's user folder."""
    import os
    from pathlib import Path

    bpy = bl.bpy
    rigmap = bl.sub("operators.rigmap")
    monkeypatch.delenv(rigmap.ENV_DIR, raising=False)
    path = rigmap.user_rigmap_dir()
    assert path == Path(bpy.utils.extension_path_user(bl.module_name, path="rigmaps"))
    assert path.is_dir() and path.name == "rigmaps" and "painanim" in str(path)
    assert str(path).startswith(os.environ["BLENDER_USER_RESOURCES"])
    assert path in bl.sub("painanim.roles")._EXTRA_DIRS   # read since the extension started
