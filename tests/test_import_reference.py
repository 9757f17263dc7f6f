"""The core's poses equal Blender's own BVH importer, on every real clip we have.

For each BVH in ../shared/mocap and sample_bvh/: the world positions from
``painanim.bvh.read`` (converted to Blender space with the importer's default axes,
scale 1) equal the evaluated bone heads of the armature ``bpy.ops.import_anim.bvh``
builds from the same file, on every 10th frame, within 1e-4 of the skeleton's height.
Then the same through our operator ``painanim.import_bvh``.
"""

import numpy as np
import pytest

from conftest import all_bvh_files

from painanim import bvh, space

FILES = all_bvh_files()
TOL = 1e-4


def _core_positions(path, scale=1.0):
    m = space.to_blender(bvh.read(path), scale)
    return m, m.world_positions()


def _heads_by_name(bl, ob, names, frames):
    scene_mod = bl.sub("operators.scene")
    heads = scene_mod.evaluated_heads(bl.bpy.context, ob, frames)
    order = [ob.pose.bones.find(n) for n in names]
    assert min(order) >= 0, "a joint has no bone of the same name"
    return heads[:, order]


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_blender_importer_matches_core(bl, path):
    bpy = bl.bpy
    motion, pos = _core_positions(path)
    bpy.ops.import_anim.bvh(filepath=str(path), global_scale=1.0)
    ob = bpy.context.view_layer.objects.active
    assert ob is not None and ob.type == "ARMATURE"
    frames = np.arange(0, motion.num_frames, 10)
    heads = _heads_by_name(bl, ob, motion.skeleton.names, frames + 1)
    height = motion.figure_height()
    err = np.abs(heads - pos[frames]).max()
    assert err <= TOL * height, f"{path.name}: max error {err:.3g} > {TOL * height:.3g}"


@pytest.mark.parametrize("rotation_mode", ["NATIVE", "QUATERNION"])
@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_our_operator_matches_core(bl, path, rotation_mode):
    bpy = bl.bpy
    motion, pos = _core_positions(path)
    res = bpy.ops.painanim.import_bvh(filepath=str(path), scale_mode="FACTOR", scale=1.0,
                                      rotation_mode=rotation_mode)
    assert res == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    assert ob.type == "ARMATURE" and ob.animation_data.action is not None
    ad = ob.animation_data
    assert ad.action_slot is not None and ad.action.is_action_layered
    frames = np.arange(0, motion.num_frames, 10)
    heads = _heads_by_name(bl, ob, motion.skeleton.names, frames + 1)
    err = np.abs(heads - pos[frames]).max()
    assert err <= TOL * motion.figure_height(), f"{path.name}: max error {err:.3g}"
