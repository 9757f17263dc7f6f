"""Scene markers for the last bake's stages, and jumping to a stage (docs/design.md §9).

After a bake, :func:`mark_stages` puts one timeline marker at the first frame of every
stage, named ``PainAnim: <stage>`` (``PainAnim: impact``, ``PainAnim: hurt loop`` ...).
A timeline marker cannot carry custom properties, so the armature remembers the
markers it made (name and frame, in the custom property :data:`OWNED_KEY`): a marker is
PainAnim's only when its name and frame are both on that list.  :func:`clear_markers`
removes exactly those; a user's marker, or one of ours the user has moved (it is theirs
now), is never touched.  ``painanim.jump_to_stage`` sets the current frame.
"""

from __future__ import annotations

import json

import bpy
from bpy.props import IntProperty, StringProperty

MARKER_PREFIX = "PainAnim: "
OWNED_KEY = "painanim_markers"


def marker_name(stage: str) -> str:
    """The marker name of a stage: ``"hurt_loop"`` -> ``"PainAnim: hurt loop"``."""
    return MARKER_PREFIX + stage.replace("_", " ")


def _owned(ob) -> list:
    """The (name, frame) pairs of the markers ``ob``'s bakes made; [] if none or unreadable."""
    try:
        pairs = json.loads(ob.get(OWNED_KEY, "[]"))
        return [(str(n), int(f)) for n, f in pairs]
    except (TypeError, ValueError):
        return []


def owned_markers(scene, ob) -> list:
    """The markers of ``scene`` that ``ob``'s last bake made (name and frame as made)."""
    pairs = set(_owned(ob))
    return [m for m in scene.timeline_markers if m.name.startswith(MARKER_PREFIX) and (m.name, m.frame) in pairs]


def clear_markers(scene, ob) -> int:
    """Remove the markers ``ob``'s bakes made in ``scene`` and forget them; returns how
    many were removed.  Other markers are left as they are."""
    gone = owned_markers(scene, ob)
    for m in gone:
        scene.timeline_markers.remove(m)
    if OWNED_KEY in ob:
        del ob[OWNED_KEY]
    return len(gone)


def mark_stages(scene, ob) -> list:
    """Replace ``ob``'s stage markers in ``scene`` with one per stage of its last bake
    (``ob.painanim.stages``), at the stage's first frame; returns the new markers."""
    clear_markers(scene, ob)
    made = [scene.timeline_markers.new(marker_name(st.name), frame=st.frame_start) for st in ob.painanim.stages]
    if made:
        ob[OWNED_KEY] = json.dumps([[m.name, m.frame] for m in made])
    return made


class PAINANIM_OT_jump_to_stage(bpy.types.Operator):
    """Go to the first frame of this stage of the last bake"""

    bl_idname = "painanim.jump_to_stage"
    bl_label = "Go to Stage"
    bl_options = {"REGISTER"}

    frame: IntProperty(name="Frame", description="Scene frame to go to", min=-1048574, max=1048574)
    stage: StringProperty(name="Stage", description="Stage named in the tooltip", options={"SKIP_SAVE"})

    @classmethod
    def description(cls, context, properties):
        what = f"the {properties.stage.replace('_', ' ')}" if properties.stage else "this stage"
        return f"Go to frame {properties.frame}, where {what} starts"

    def execute(self, context):
        context.scene.frame_set(self.frame)
        return {"FINISHED"}


classes = (PAINANIM_OT_jump_to_stage,)

register, unregister = bpy.utils.register_classes_factory(classes)
