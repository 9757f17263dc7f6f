"""``painanim.import_bvh`` in real Blender 5.2 gives the poses the numpy core computes.

For every sample clip: the world positions from the core shipped in the installed
extension (``bvh.read`` + ``space.to_blender``) equal the evaluated bone heads of the
armature our operator builds, on every 10th frame, within 1e-4 of the figure's height,
in both rotation modes and with the automatic unit guess; Blender 5.2's own BVH importer
agrees with the core too (the same checks the bpy-module tests make on 4.5 and 5.0).
Bad input is reported as an operator error and leaves the file unchanged.
"""

import numpy as np
import pytest
from conftest import TOL, evaluated_heads, require_operator, sample_files

FILES = sample_files()
STEP = 10


def _check(bpy, core, path, ob, scale, frame_start=1):
    m = core.space.to_blender(core.bvh.read(path), scale)
    pos = m.world_positions()
    frames = np.arange(0, m.num_frames, STEP)
    heads = evaluated_heads(bpy, ob, frames + frame_start, m.skeleton.names)
    err = float(np.abs(heads - pos[frames]).max())
    limit = TOL * m.figure_height()
    print(f"{path.name} (scale {scale:g}): {len(frames)} frames x {len(m.skeleton.names)} bones, "
          f"max error {err:.2e} (limit {limit:.2e}, scene units)")
    assert err <= limit, f"{path.name}: max error {err:.3g} > {limit:.3g}"
    return m


@pytest.mark.parametrize("rotation_mode", ["NATIVE", "QUATERNION"])
@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_import_matches_core(bpy, core, path, rotation_mode):
    require_operator(bpy, "painanim.import_bvh")
    # one key per file frame (the default resamples to the scene's rate), as the core reads it
    res = bpy.ops.painanim.import_bvh(filepath=str(path), scale_mode="FACTOR", scale=1.0,
                                      rotation_mode=rotation_mode, fps_mode="KEEP")
    assert res == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    assert ob is not None and ob.type == "ARMATURE"
    ad = ob.animation_data
    assert ad.action is not None and ad.action.is_action_layered and ad.action_slot is not None
    m = _check(bpy, core, path, ob, 1.0)
    assert len(ob.data.bones) == len(m.skeleton.names)


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_import_auto_scale_matches_core(bpy, core, path):
    require_operator(bpy, "painanim.import_bvh")
    assert bpy.ops.painanim.import_bvh(filepath=str(path), fps_mode="KEEP") == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    factor, _unit = core.space.guess_scale(core.bvh.read(path))
    m = _check(bpy, core, path, ob, factor)
    assert 1.0 < m.figure_height() < 2.3, "the automatic scale must give a human in metres"


@pytest.mark.parametrize("path", FILES, ids=[p.name for p in FILES])
def test_blender_52_importer_matches_core(bpy, core, path):
    assert bpy.ops.import_anim.bvh(filepath=str(path), global_scale=1.0) == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    assert ob is not None and ob.type == "ARMATURE"
    _check(bpy, core, path, ob, 1.0)


def _snapshot(bpy):
    return (sorted(o.name for o in bpy.data.objects), sorted(a.name for a in bpy.data.actions),
            sorted(a.name for a in bpy.data.armatures))


def test_bad_file_is_an_error_and_changes_nothing(bpy, tmp_path):
    require_operator(bpy, "painanim.import_bvh")
    bpy.ops.painanim.import_bvh(filepath=str(FILES[0]))
    before = _snapshot(bpy)
    bad = tmp_path / "broken.bvh"
    bad.write_text("HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n")
    with pytest.raises(RuntimeError) as err:
        bpy.ops.painanim.import_bvh(filepath=str(bad))
    assert "broken.bvh" in str(err.value)
    with pytest.raises(RuntimeError, match="No such file"):
        bpy.ops.painanim.import_bvh(filepath=str(tmp_path / "missing.bvh"))
    assert _snapshot(bpy) == before
