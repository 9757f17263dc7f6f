"""The ``painanim.import_bvh`` operator (File > Import and the Pain sidebar)."""

from __future__ import annotations

import bpy
from bpy.props import BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty, StringProperty

from bpy_extras.io_utils import ImportHelper, orientation_helper

from . import bvh_import


@orientation_helper(axis_forward="-Z", axis_up="Y")
class PAINANIM_OT_import_bvh(bpy.types.Operator, ImportHelper):
    """Import BVH motion-capture files, each as an armature with a slotted action (or as a new action
    on the active armature)"""

    bl_idname = "painanim.import_bvh"
    bl_label = "Import BVH (PainAnim)"
    bl_options = {"REGISTER", "UNDO", "PRESET"}

    filename_ext = ".bvh"
    filter_glob: StringProperty(default="*.bvh", options={"HIDDEN"})
    # Several files at once (the file browser's multiple selection, a drop of several).
    files: CollectionProperty(type=bpy.types.OperatorFileListElement, options={"HIDDEN", "SKIP_SAVE"})
    directory: StringProperty(subtype="DIR_PATH", options={"HIDDEN", "SKIP_SAVE"})

    scale_mode: EnumProperty(
        name="Scale",
        description="How file units become metres",
        items=(("AUTO", "Automatic", "Guess the unit from the skeleton's height (cm, mm, inches, CMU units, m)"),
               ("FACTOR", "Factor", "Multiply file units by the Factor")),
        default="AUTO",
    )
    scale: FloatProperty(
        name="Factor", description="Metres per file unit when Scale is Factor",
        default=0.01, min=1e-6, max=1e6, soft_min=1e-4, soft_max=100.0, precision=4,
    )
    frame_start: IntProperty(
        name="Start Frame", description="Scene frame of the clip's first frame", default=1,
        min=-1048574, max=1048574,
    )
    fps_mode: EnumProperty(
        name="Frame Rate", description="How the file's frame rate meets the scene's",
        items=bvh_import.FPS_MODES, default=bvh_import.FPS_MODE_DEFAULT,
    )
    rotation_mode: EnumProperty(
        name="Rotation",
        description="Rotation channels written to the action",
        items=(("NATIVE", "Euler (File Order)", "Euler curves in each joint's channel order, as Blender's importer"),
               ("QUATERNION", "Quaternion", "Quaternion curves (no gimbal lock)")),
        default="NATIVE",
    )
    action_name: StringProperty(
        name="Action Name", description="Name of the new action (empty: the file's name)", default="",
    )
    target: EnumProperty(
        name="Target",
        description="Where the clip goes",
        items=(("NEW", "New Armature", "Build a new armature from the file's skeleton"),
               ("ACTIVE", "Active Armature", "Retarget the clip onto the active armature as a new action "
                                             "(bones matched by name, then by role)")),
        default="NEW",
    )
    source_roles: StringProperty(
        name="File Roles", default="",
        description="Override bone roles of the file's skeleton when retargeting, e.g. \"hand_r=RightHand, "
                    "head=Head\" (roles: pelvis, spine_lower, spine_mid, chest, neck, head, clavicle_l, upper_arm_l, "
                    "forearm_l, hand_l, thigh_l, shin_l, foot_l, toe_l and _r)",
    )
    target_roles: StringProperty(
        name="Armature Roles", default="",
        description="Override bone roles of the active armature when retargeting, e.g. \"forearm_l=arm_lower.L\"",
    )
    update_scene_range: BoolProperty(
        name="Extend Scene Range", description="Extend the scene's end frame to the clip's last frame",
        default=True,
    )
    use_cyclic: BoolProperty(
        name="Loop", description="Loop the animation: a Cycles modifier on every curve (as Blender's importer)",
        default=False,
    )

    def invoke(self, context, event):
        # A drop on the 3D View (PAINANIM_FH_bvh) comes with the file set: the options
        # in a dialog; otherwise the file browser.
        return self.invoke_popup(context)

    def paths(self) -> list:
        """The files to import: the selected ones in ``directory``, else ``filepath``."""
        import os

        names = [f.name for f in self.files if f.name]
        if names and self.directory:
            return [os.path.join(self.directory, n) for n in names]
        return [self.filepath]

    def execute(self, context):
        from ..painanim.bvh import BvhError

        target = None
        if self.target == "ACTIVE":
            target = context.active_object
            if target is None or target.type != "ARMATURE":
                self.report({"ERROR"}, "Target is Active Armature, but the active object is not an armature")
                return {"CANCELLED"}
        paths = self.paths()
        try:
            src_roles = bvh_import.parse_role_overrides(self.source_roles)
            dst_roles = bvh_import.parse_role_overrides(self.target_roles)
            bvh_import.load_files(
                context, paths,
                scale="AUTO" if self.scale_mode == "AUTO" else self.scale,
                axis_forward=self.axis_forward, axis_up=self.axis_up,
                frame_start=self.frame_start, fps_mode=self.fps_mode,
                action_name=self.action_name, rotation_mode=self.rotation_mode,
                update_scene_range=self.update_scene_range, target=target, roles=src_roles,
                target_roles=dst_roles, cyclic=self.use_cyclic, report=self.report,
            )
        except (BvhError, OSError, ValueError, TypeError, ArithmeticError, MemoryError, RuntimeError) as exc:
            # load_files has put the scene back as it was (docs/design.md §11).
            self.report({"ERROR"}, str(exc).strip() or type(exc).__name__)
            return {"CANCELLED"}
        if len(paths) > 1:
            self.report({"INFO"}, f"Imported {len(paths)} files")
        return {"FINISHED"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop(self, "target")
        layout.prop(self, "scale_mode")
        row = layout.row()
        row.active = self.scale_mode == "FACTOR"
        row.prop(self, "scale")
        layout.prop(self, "axis_forward")
        layout.prop(self, "axis_up")
        layout.prop(self, "frame_start")
        layout.prop(self, "fps_mode")
        layout.prop(self, "rotation_mode")
        layout.prop(self, "action_name")
        layout.prop(self, "update_scene_range")
        layout.prop(self, "use_cyclic")
        col = layout.column()
        col.active = self.target == "ACTIVE"
        col.prop(self, "source_roles")
        col.prop(self, "target_roles")


class PAINANIM_FH_bvh(bpy.types.FileHandler):
    """Drop .bvh files on the 3D View to import them with PainAnim."""

    bl_idname = "PAINANIM_FH_bvh"
    bl_label = "BVH (PainAnim)"
    bl_import_operator = "painanim.import_bvh"
    bl_file_extensions = ".bvh"

    @classmethod
    def poll_drop(cls, context):
        return context.area is not None and context.area.type == "VIEW_3D"


def menu_func_import(self, context):
    self.layout.operator(PAINANIM_OT_import_bvh.bl_idname, text="Motion Capture, PainAnim (.bvh)")


classes = (PAINANIM_OT_import_bvh, PAINANIM_FH_bvh)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.TOPBAR_MT_file_import.append(menu_func_import)


def unregister():
    bpy.types.TOPBAR_MT_file_import.remove(menu_func_import)
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
