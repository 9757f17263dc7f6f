"""Enable the PainAnim extension from this checkout in a throw-away Blender user directory.

For scripts run with the PyPI ``bpy`` module (demo, bench, batch): import this module
before anything imports ``bpy``; ``enable()`` returns the extension's module name.  The
user's real Blender configuration is never read or written.

One core: scripts import the core as ``painanim`` (the repository root is put on
``sys.path``) and the extension imports it as ``bl_ext.painanim_checkout.painanim.painanim``.
``enable()`` first enters the plain modules in ``sys.modules`` under the extension's
names too (:func:`share_core`), so both names are the same module objects and no core
file is loaded twice (the test suite does the same: see ``tests/conftest.py``).
"""

from __future__ import annotations

import atexit
import os
import shutil
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
REPO_MODULE = "painanim_checkout"
MODULE = f"bl_ext.{REPO_MODULE}.painanim"

_user_dir = tempfile.mkdtemp(prefix="painanim_user_")
os.environ.setdefault("BLENDER_USER_RESOURCES", _user_dir)
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))
if str(REPO / "tests") not in sys.path:
    sys.path.append(str(REPO / "tests"))   # core_alias (shared with the tests)
from core_alias import share_core  # noqa: E402

_state = {}


def _raise(exc):
    raise exc


def enable() -> str:
    """Enable the extension (once per process) and return its module name."""
    if "module" in _state:
        return MODULE
    import bpy  # first: it puts Blender's script modules (addon_utils) on sys.path

    import addon_utils

    parent = Path(tempfile.mkdtemp(prefix="painanim_repo_"))
    (parent / "painanim").symlink_to(REPO, target_is_directory=True)
    bpy.context.preferences.extensions.repos.new(name=REPO_MODULE, module=REPO_MODULE,
                                                 custom_directory=str(parent), source="USER")
    share_core(MODULE)  # before the extension is imported: see the module docstring
    _state["module"] = addon_utils.enable(MODULE, default_set=True, handle_error=_raise)
    _state["parent"] = parent
    atexit.register(disable)
    return MODULE


def disable() -> None:
    """Unregister (bpy 4.5 hangs at exit while classes are registered) and clean up."""
    mod = _state.pop("module", None)
    if mod is None:
        return
    import bpy

    import addon_utils

    addon_utils.disable(MODULE, default_set=True)
    if hasattr(bpy.types, "PAINANIM_PT_main"):
        mod.unregister()
    shutil.rmtree(_state.pop("parent", ""), ignore_errors=True)
    shutil.rmtree(_user_dir, ignore_errors=True)


def sub(name: str):
    """A submodule of the enabled extension, e.g. ``sub("operators.keys")``."""
    import importlib

    enable()
    return importlib.import_module(f"{MODULE}.{name}")
