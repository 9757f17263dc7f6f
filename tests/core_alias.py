"""One core module object for the plain ``painanim`` import and the enabled extension.

Used by ``tests/conftest.py`` and ``tools/blender_env.py`` (see the conftest's module
docstring for why).  Imports nothing from Blender.
"""

from __future__ import annotations

import sys


def share_core(extension_module: str) -> None:
    """Make the extension ``extension_module`` use the core imported as ``painanim``.

    Imports ``painanim`` and every module of it (subpackages included) and enters each
    in ``sys.modules`` under ``<extension_module>.painanim...`` as well.  Call it before
    the extension is first imported.  Raises RuntimeError if the extension's copy of the
    core is already loaded (too late to share it).
    """
    import importlib
    import pkgutil

    import painanim

    alias = f"{extension_module}.painanim"
    if sys.modules.get(alias, painanim) is not painanim:
        raise RuntimeError(f"{alias} is already a separate module")
    sys.modules[alias] = painanim
    for info in pkgutil.walk_packages(painanim.__path__, "painanim."):
        sys.modules[alias + info.name[len("painanim"):]] = importlib.import_module(info.name)
