# SPDX-License-Identifier: GPL-3.0-or-later
"""PainAnim: make motion-capture characters react to being hurt.

The extension's root: registers ``operators`` then ``panels`` and unregisters them in
reverse.  Errors propagate, so a broken registration is never hidden.
The numpy core is the ``painanim`` sub-package; it never imports Blender modules.
"""

from . import operators, panels

_modules = (operators, panels)


def register():
    for m in _modules:
        m.register()


def unregister():
    for m in reversed(_modules):
        m.unregister()
