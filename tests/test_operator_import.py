"""``painanim.import_bvh``: options, bad input, and registration."""

import numpy as np
import pytest
from bvh_fixtures import BAD, GOOD
from conftest import SAMPLES, mocap
from evaluated import evaluated_heads

from painanim import bvh, space


def _snapshot(bpy):
    sc = bpy.context.scene
    return {
        "objects": sorted(o.name for o in bpy.data.objects),
        "actions": sorted(a.name for a in bpy.data.actions),
        "armatures": sorted(a.name for a in bpy.data.armatures),
        "collections": sorted(c.name for c in bpy.data.collections),
        "scene": (sc.render.fps, sc.render.fps_base, sc.frame_start, sc.frame_end, sc.frame_current),
    }


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_is_reported_and_changes_nothing(bl, tmp_path, case):
    bpy = bl.bpy
    data, line = BAD[case]
    path = tmp_path / f"{case}.bvh"
    path.write_bytes(data if isinstance(data, bytes) else data.encode())
    # Something of the user's in the scene, so "unchanged" means something.
    bpy.ops.painanim.import_bvh(filepath=str(SAMPLES / "walk_cmu_131_01.bvh"))
    before = _snapshot(bpy)
    with pytest.raises(bvh.BvhError) as info:
        bvh.read(path)
    assert info.value.line == line, f"{case}: {info.value}"
    assert str(path) in str(info.value) and "expected" in str(info.value)
    with pytest.raises(RuntimeError) as op_err:   # ERROR report + CANCELLED raises in bpy.ops
        bpy.ops.painanim.import_bvh(filepath=str(path))
    assert f"line {line}" in str(op_err.value) and path.name in str(op_err.value)
    assert _snapshot(bpy) == before


def test_missing_file_is_reported(bl, tmp_path):
    bpy = bl.bpy
    before = _snapshot(bpy)
    with pytest.raises(RuntimeError, match="No such file"):
        bpy.ops.painanim.import_bvh(filepath=str(tmp_path / "nope.bvh"))
    assert _snapshot(bpy) == before


def test_import_options(bl, tmp_path):
    bpy = bl.bpy
    path = tmp_path / "tiny.bvh"
    path.write_text(GOOD)
    sc = bpy.context.scene
    sc.render.fps = 24
    assert bpy.ops.painanim.import_bvh(filepath=str(path), scale_mode="FACTOR", scale=0.5, frame_start=10,
                                       action_name="Mine", fps_mode="SET_SCENE") == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    act = ob.animation_data.action
    assert act.name == "Mine"
    assert tuple(act.frame_range) == (10.0, 11.0)
    assert sc.render.fps == 30 and abs(sc.render.fps_base * 30 / 30.0003 - 1) < 1e-3
    # Root at frame 11: (1, 90, 0) file cm -> Blender (x, -z, y) * 0.5
    sc.frame_set(11)
    head = np.array(ob.pose.bones["Hips"].head)
    assert np.allclose(head, [0.5, 0.0, 45.0], atol=1e-5)
    # The slot is the object's; the action is layered (slotted), with no legacy curves.
    assert ob.animation_data.action_slot.identifier == "OB" + ob.name


def test_resample_to_scene_rate(bl):
    bpy = bl.bpy
    bpy.context.scene.render.fps = 30
    src = mocap("cmu/cmu_131_01_start_walk_stop.bvh")
    assert bpy.ops.painanim.import_bvh(filepath=str(src), fps_mode="RESAMPLE") == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    lo, hi = ob.animation_data.action.frame_range
    m = bvh.read(src)
    assert int(hi - lo + 1) == int((m.num_frames - 1) / m.fps * 30 + 1e-6) + 1
    # Every 4th source frame is a key frame at 30 fps: same pose.
    ref = space.to_blender(m).world_positions()
    heads = evaluated_heads(bpy.context, ob, [1, 11, 101])
    order = [ob.pose.bones.find(n) for n in m.skeleton.names]
    assert np.abs(heads[:, order] - ref[[0, 40, 400]]).max() < 1e-4 * 1.7


def test_auto_scale_is_metres(bl):
    bpy = bl.bpy
    for name in ("walk_cmu_131_01.bvh", "reaction_boxing_hit_fall_getup.bvh"):
        bpy.ops.painanim.import_bvh(filepath=str(SAMPLES / name))
        ob = bpy.context.view_layer.objects.active
        heights = [b.head_local.z for b in ob.data.bones] + [b.tail_local.z for b in ob.data.bones]
        assert 1.0 < max(heights) - min(heights) < 2.2, name


def test_register_unregister_twenty_times(bl):
    import addon_utils
    bpy = bl.bpy

    def painanim_classes():
        return sorted(n for n in dir(bpy.types) if n.startswith("PAINANIM_"))

    registered = painanim_classes()
    assert "PAINANIM_OT_import_bvh" in registered and "PAINANIM_PT_main" in registered

    def _raise(e):
        raise e

    for _ in range(20):
        addon_utils.disable(bl.module_name, default_set=True, handle_error=_raise)
        assert painanim_classes() == []
        assert not hasattr(bpy.ops.painanim, "import_bvh") or not _op_exists(bpy, "import_bvh")
        addon_utils.enable(bl.module_name, default_set=True, handle_error=_raise)
        assert painanim_classes() == registered
    menu_draws = [f for f in bpy.types.TOPBAR_MT_file_import._dyn_ui_initialize() if
                  getattr(f, "__module__", "").startswith(bl.module_name)]
    assert len(menu_draws) == 1, "the File > Import entry must be added exactly once"


def _op_exists(bpy, name):
    try:
        getattr(bpy.ops.painanim, name).get_rna_type()
        return True
    except (KeyError, AttributeError):
        return False


def _files(paths):
    return {"directory": str(paths[0].parent), "files": [{"name": p.name} for p in paths]}


def test_several_files_at_once(bl, tmp_path):
    """The file browser's multiple selection (and a drop of several files): one armature
    each, or, onto the active armature, one new action each."""
    bpy = bl.bpy
    walk = tmp_path / "walk.bvh"
    walk.write_bytes((SAMPLES / "walk_cmu_131_01.bvh").read_bytes())
    tiny = tmp_path / "tiny.bvh"
    tiny.write_text(GOOD)
    assert bpy.ops.painanim.import_bvh(**_files([walk, tiny])) == {"FINISHED"}
    arms = sorted((o.name, o.animation_data.action.name) for o in bpy.data.objects if o.type == "ARMATURE")
    assert arms == [("tiny", "tiny"), ("walk", "walk")]
    # Onto one rig: the walk twice as two actions, the rig's bones untouched.
    rig = bpy.data.objects["walk"]
    bpy.context.view_layer.objects.active = rig
    bones = [tuple(np.array(b.matrix_local).ravel()) for b in rig.data.bones]
    other = tmp_path / "walk_again.bvh"
    other.write_bytes(walk.read_bytes())
    n_actions = len(bpy.data.actions)
    assert bpy.ops.painanim.import_bvh(target="ACTIVE", **_files([walk, other])) == {"FINISHED"}
    assert len(bpy.data.actions) == n_actions + 2
    assert [tuple(np.array(b.matrix_local).ravel()) for b in rig.data.bones] == bones


def test_several_files_with_a_bad_one_change_nothing(bl, tmp_path):
    bpy = bl.bpy
    good = tmp_path / "a_good.bvh"
    good.write_text(GOOD)
    data, line = BAD["non_numeric"]
    bad = tmp_path / "b_bad.bvh"
    bad.write_text(data)
    before = _snapshot(bpy)
    with pytest.raises(RuntimeError, match=f"b_bad.bvh, line {line}"):
        bpy.ops.painanim.import_bvh(**_files([good, bad]))
    assert _snapshot(bpy) == before
    # A failure after the first file went in (a retarget onto a rig without legs) takes
    # the first import back out too.
    bpy.ops.painanim.import_bvh(filepath=str(good))
    walk = tmp_path / "c_walk.bvh"
    walk.write_bytes((SAMPLES / "walk_cmu_131_01.bvh").read_bytes())
    before = _snapshot(bpy)
    with pytest.raises(RuntimeError, match="thigh"):
        bpy.ops.painanim.import_bvh(target="ACTIVE", **_files([good, walk]))
    assert _snapshot(bpy) == before


def test_loop_option_repeats_the_clip(bl, tmp_path):
    bpy = bl.bpy
    keys = bl.sub("operators.keys")
    readback = bl.sub("operators.readback")
    path = SAMPLES / "walk_cmu_131_01.bvh"
    assert bpy.ops.painanim.import_bvh(filepath=str(path), use_cyclic=True) == {"FINISHED"}
    ad = bpy.context.view_layer.objects.active.animation_data
    cb = keys.channelbag_for(ad.action, ad.action_slot)
    assert all([m.type for m in fc.modifiers] == ["CYCLES"] for fc in cb.fcurves)
    lo, hi = ad.action.frame_range
    for fc in list(cb.fcurves)[:6]:
        assert abs(fc.evaluate(hi + 3) - fc.evaluate(lo + 3)) < 1e-6
    # Reading the clip back (as a bake does) sees the keys themselves.
    ob = bpy.context.view_layer.objects.active
    looped = readback.read_motion(ob)
    assert bpy.ops.painanim.import_bvh(filepath=str(path)) == {"FINISHED"}
    plain = readback.read_motion(bpy.context.view_layer.objects.active)
    np.testing.assert_array_equal(looped.rotations, plain.rotations)


def test_bvh_files_dropped_on_the_3d_view_use_painanim(bl):
    bpy = bl.bpy
    fh = bpy.types.FileHandler.bl_rna_get_subclass_py("PAINANIM_FH_bvh")
    assert fh is not None and fh.bl_import_operator == "painanim.import_bvh"
    assert fh.bl_file_extensions == ".bvh"
