"""Everything that touches Blender data: scene I/O, baking, operators, the CLI command.

Each submodule with Blender classes has ``register()``/``unregister()``; they run in
the order of ``modules`` and in reverse, and errors propagate.
"""

from . import ops_import

modules = (ops_import,)


def register():
    for m in modules:
        m.register()


def unregister():
    for m in reversed(modules):
        m.unregister()
