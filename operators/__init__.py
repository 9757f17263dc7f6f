"""Everything that touches Blender data: scene I/O, baking, operators, the CLI command.

Each submodule with Blender classes has ``register()``/``unregister()``; they run in
the order of ``modules`` and in reverse, and errors propagate.  The batch command
``blender -c painanim`` is registered last and removed first.
"""

import bpy

from . import mannequin, markers, ops_import, ops_pain, presets, props, rigmap

modules = (props, ops_import, ops_pain, markers, mannequin, presets, rigmap)
_cli_handle = None


def _cli(argv):
    from . import cli

    return cli.cli_main(argv)


def register():
    global _cli_handle
    for m in modules:
        m.register()
    _cli_handle = bpy.utils.register_cli_command("painanim", _cli)


def unregister():
    global _cli_handle
    if _cli_handle is not None:
        bpy.utils.unregister_cli_command(_cli_handle)
        _cli_handle = None
    for m in reversed(modules):
        m.unregister()
