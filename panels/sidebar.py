"""The "Pain" tab of the 3D View sidebar."""

import bpy


class PAINANIM_PT_main(bpy.types.Panel):
    """PainAnim: import mocap and make it hurt"""

    bl_label = "PainAnim"
    bl_idname = "PAINANIM_PT_main"
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Pain"

    def draw(self, context):
        layout = self.layout
        col = layout.column(align=True)
        col.operator("painanim.import_bvh", text="Import BVH", icon="IMPORT")


classes = (PAINANIM_PT_main,)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
