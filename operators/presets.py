"""Pain presets through Blender's preset system: a menu of Python preset files and an
operator that saves the current pain and timing settings as a new one, or removes one.

The extension ships a few (``presets/painanim/*.py`` next to ``blender_manifest.toml``:
Default, Stoic, Dramatic, Long Pain, Quick Shake-Off); its root is registered as a preset
path (``bpy.utils.register_preset_path``), so Blender's ``Menu.draw_preset`` lists them
together with the user's own, which ``painanim.pain_preset_add`` writes to the user's
``scripts/presets/painanim``.  Blender treats the shipped ones as read-only.  A preset
sets every field of :data:`PRESET_FIELDS` (how much and how long it hurts, how the hand
and the blends move), never the clips, frame ranges or what was hit.
"""

from __future__ import annotations

from pathlib import Path

import bpy

from bl_operators.presets import AddPresetBase

PRESET_SUBDIR = "painanim"
EXTENSION_ROOT = Path(__file__).absolute().parents[1]   # not resolved: Blender must see it in the repository
SHIPPED_DIR = EXTENSION_ROOT / "presets" / PRESET_SUBDIR

PRESET_FIELDS = (
    "pain_strength", "pain_decay", "theta_lower", "theta_upper", "use_stationary_time", "stationary_seconds",
    "min_loop_seconds", "min_lower_return_seconds", "blend_seconds", "blend_curve", "return_seconds",
    "walk_restart_seconds", "final_walk_seconds", "hand_delay_seconds", "hand_seconds", "hand_curve",
)
"""The settings a pain preset holds (properties of ``Object.painanim``)."""


class PAINANIM_MT_pain_presets(bpy.types.Menu):
    """Pain presets: how much and how long it hurts"""

    bl_label = "Pain Presets"
    preset_subdir = PRESET_SUBDIR
    preset_operator = "script.execute_preset"
    draw = bpy.types.Menu.draw_preset


class PAINANIM_OT_pain_preset_add(AddPresetBase, bpy.types.Operator):
    """Save the pain and timing settings as a preset (or remove the chosen one)"""

    bl_idname = "painanim.pain_preset_add"
    bl_label = "Add Pain Preset"
    preset_menu = "PAINANIM_MT_pain_presets"
    preset_subdir = PRESET_SUBDIR
    preset_defines = ["p = bpy.context.active_object.painanim"]
    preset_values = [f"p.{name}" for name in PRESET_FIELDS]

    @classmethod
    def poll(cls, context):
        ob = context.active_object
        return ob is not None and ob.type == "ARMATURE"


def shipped_presets() -> list:
    """The preset files the extension ships, by name."""
    return sorted(SHIPPED_DIR.glob("*.py"))


classes = (PAINANIM_MT_pain_presets, PAINANIM_OT_pain_preset_add)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.utils.register_preset_path(str(EXTENSION_ROOT))


def unregister():
    bpy.utils.unregister_preset_path(str(EXTENSION_ROOT))
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
