"""PainAnim's user interface: the 3D View sidebar tab "Pain" (UI code only)."""

from . import overlay, sidebar

modules = (sidebar, overlay)


def register():
    for m in modules:
        m.register()


def unregister():
    for m in reversed(modules):
        m.unregister()
