"""What Blender evaluates, for the tests that compare it with the core (and the import
benchmark): bone heads through the depsgraph, given a ``bpy`` context and object."""

from __future__ import annotations

import numpy as np


def evaluated_heads(context, ob, frames) -> np.ndarray:
    """World positions ``(F, J, 3)`` of the bone heads as Blender evaluates them.

    Goes through the depsgraph frame by frame (``scene.frame_set``), so the NLA,
    constraints and drivers all apply.  Bone order is the armature's.
    """
    scene = context.scene
    frame_orig = scene.frame_current
    pbs = ob.pose.bones
    n = len(pbs)
    out = np.empty((len(frames), n, 3))
    buf = np.empty(n * 3, dtype=np.float32)
    try:
        for i, f in enumerate(frames):
            scene.frame_set(int(f))
            pbs.foreach_get("head", buf)
            mw = np.array(ob.matrix_world)
            h = buf.reshape(n, 3).astype(float)
            out[i] = h @ mw[:3, :3].T + mw[:3, 3]
    finally:
        scene.frame_set(frame_orig)
    return out
