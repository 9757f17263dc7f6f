"""The scene's own settings PainAnim reads and sets: its frame rate.

The rest of the Blender boundary lives beside it: :mod:`.rig` (armatures and their
rest pose), :mod:`.keys` (actions, channelbags, key writing), :mod:`.readback`
(actions back into core Motions) and :mod:`.nla` (the NLA tracks PainAnim owns).
"""

from __future__ import annotations


def scene_fps(scene_data) -> float:
    """The scene's frame rate in frames per second (``fps / fps_base``)."""
    return scene_data.render.fps / scene_data.render.fps_base


def set_scene_fps(scene_data, fps: float) -> None:
    """Set ``scene.render.fps``/``fps_base`` to ``fps`` (integer rate where it is one)."""
    r = scene_data.render
    rounded = round(fps)
    if abs(fps - rounded) < 1e-3 * fps:
        r.fps, r.fps_base = int(rounded), 1.0
    else:
        base = max(1, int(round(fps))) / fps
        r.fps, r.fps_base = max(1, int(round(fps))), base
