"""Viewport overlay: the impact point drawn as a dot on the struck bone (UI only).

Shown for the active armature when it has a custom impact point, or after a bake (the
point the bake used, which follows the bone as it moves).
"""

import bpy

import numpy as np

_handle = None
_COLOR = (1.0, 0.15, 0.1, 1.0)


def impact_world_point(ob):
    """World position of the impact point on ``ob``'s current pose, or None."""
    if ob is None or ob.type != "ARMATURE" or not hasattr(ob, "painanim"):
        return None
    p = ob.painanim
    if p.use_impact_point:
        bone, local = p.impact_bone, np.array(p.impact_point)
    else:
        rep = p.last_bake()
        if rep is None:
            return None
        bone, local = rep.impact_bone, rep.impact_point
        local = np.array(local, dtype=float)
    pb = ob.pose.bones.get(bone) if bone else None
    if pb is None:
        return None
    m = np.array(pb.matrix)
    rest = np.array(ob.data.bones[bone].matrix_local)
    # The core's bone frame is armature axes at rest: world = head + (M B^-1) p.
    point = m[:3, 3] + (m[:3, :3] @ rest[:3, :3].T) @ local
    mw = np.array(ob.matrix_world)
    return mw[:3, :3] @ point + mw[:3, 3]


def _draw():
    import gpu
    from gpu_extras.batch import batch_for_shader

    ob = bpy.context.active_object
    point = impact_world_point(ob)
    if point is None:
        return
    try:
        shader = gpu.shader.from_builtin("POINT_UNIFORM_COLOR")
    except (ValueError, TypeError):
        shader = gpu.shader.from_builtin("UNIFORM_COLOR")
    batch = batch_for_shader(shader, "POINTS", {"pos": [tuple(point)]})
    gpu.state.point_size_set(12.0)
    gpu.state.depth_test_set("NONE")
    shader.uniform_float("color", _COLOR)
    batch.draw(shader)
    gpu.state.point_size_set(1.0)


def register():
    global _handle
    _handle = bpy.types.SpaceView3D.draw_handler_add(_draw, (), "WINDOW", "POST_VIEW")


def unregister():
    global _handle
    if _handle is not None:
        bpy.types.SpaceView3D.draw_handler_remove(_handle, "WINDOW")
        _handle = None
