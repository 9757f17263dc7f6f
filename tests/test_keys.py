"""operators.keys.write_curves: the bulk key writer every import and bake goes through.

On Blender 5.0+ it copies a LINEAR template curve per array index
(``fcurves.new_from_fcurve``) instead of ``keyframe_points.add`` plus a per-key
interpolation write; on 4.5 it adds keys.  Either way every curve must come out with
exactly its keys, all LINEAR, in its group, with no template left behind, and evaluate
linearly between keys whether or not handles were recomputed.
"""

from __future__ import annotations

import numpy as np
import pytest


def _channelbag(bl):
    keys = bl.sub("operators.keys")
    action, slot, cb = keys.new_action("written", "OBArmature", owned=False)
    return keys, action, cb


@pytest.mark.parametrize("handles", [True, False])
def test_curves_keys_groups_and_linear_keys(bl, handles):
    keys, action, cb = _channelbag(bl)
    rng = np.random.default_rng(0)
    K = 500
    curves = [('pose.bones["A"].location', 0), ('pose.bones["A"].location', 1), ('pose.bones["A"].location', 2),
              ('pose.bones["A"].rotation_quaternion', 0), ('pose.bones["A"].rotation_quaternion', 3),
              ('pose.bones["B b"].rotation_euler', 2), ('pose.bones["B b"].rotation_euler', 0)]
    groups = ["A", "A", "A", "A", "A", "B b", None]
    frames = np.arange(K) * 2.0 + 10.0
    values = rng.normal(size=(K, len(curves)))
    keys.write_curves(cb, curves, frames, values, groups=groups, handles=handles)
    assert [(fc.data_path, fc.array_index) for fc in cb.fcurves] == curves
    for c, fc in enumerate(cb.fcurves):
        kp = fc.keyframe_points
        assert len(kp) == K
        co = np.empty(2 * K, np.float32)
        kp.foreach_get("co", co)
        co = co.reshape(K, 2)
        assert np.array_equal(co[:, 0], frames.astype(np.float32))
        assert np.array_equal(co[:, 1], values[:, c].astype(np.float32))
        ipo = np.empty(K, np.int32)
        kp.foreach_get("interpolation", ipo)
        assert (ipo == keys.LINEAR).all()
        assert (fc.group.name if fc.group else None) == groups[c]
        # Linear between keys, whatever the handles.
        mid = [fc.evaluate(f + 1.0) for f in frames[:-1:37]]
        expect = 0.5 * (co[:-1:37, 1] + co[1::37, 1])
        assert np.allclose(mid, expect, atol=1e-6)
        hl = np.empty(2 * K, np.float32)
        kp.foreach_get("handle_left", hl)
        if handles:
            # Recomputed: each left handle sits before its key.
            assert (hl.reshape(K, 2)[:, 0] < co[:, 0]).all()
    assert not any(fc.data_path == keys._TEMPLATE_PATH for fc in cb.fcurves)


def test_an_empty_write_makes_empty_curves(bl):
    keys, action, cb = _channelbag(bl)
    keys.write_curves(cb, [('pose.bones["A"].location', 1)], np.zeros(0), np.zeros((0, 1)))
    assert [(fc.data_path, len(fc.keyframe_points)) for fc in cb.fcurves] == [('pose.bones["A"].location', 0)]


def test_imported_keys_are_linear_and_evaluate_between_frames(bl):
    from clips import SAMPLES

    bpy = bl.bpy
    keys = bl.sub("operators.keys")
    path = SAMPLES / "walk_cmu_131_01.bvh"
    assert bpy.ops.painanim.import_bvh(filepath=str(path)) == {"FINISHED"}
    ad = bpy.context.view_layer.objects.active.animation_data
    cb = keys.channelbag_for(ad.action, ad.action_slot)
    assert len(cb.fcurves) == 96
    for fc in cb.fcurves:
        kp = fc.keyframe_points
        ipo = np.empty(len(kp), np.int32)
        kp.foreach_get("interpolation", ipo)
        assert (ipo == keys.LINEAR).all(), fc.data_path
    fc = cb.fcurves[5]
    co = np.empty(2 * len(fc.keyframe_points), np.float32)
    fc.keyframe_points.foreach_get("co", co)
    co = co.reshape(-1, 2)
    assert np.isclose(fc.evaluate(co[100, 0] + 0.25), 0.75 * co[100, 1] + 0.25 * co[101, 1], atol=1e-6)
