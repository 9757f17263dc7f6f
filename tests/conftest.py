"""Shared fixtures.

Core tests (numpy only) need nothing from here.  Blender tests ask for the ``bl``
fixture: it imports the PyPI ``bpy`` module with a throw-away user directory (never
the user's real config), enables the extension from a temporary extension repository
that links to this checkout, and resets to an empty file before each test.

One core, one module object.  Tests import the core as ``painanim`` (the repository root
is put on ``sys.path`` below), and the enabled extension imports it relatively as
``bl_ext.painanim_dev.painanim.painanim``.  Left alone, Python would load every core
file twice, once per name, and a ``Motion`` made by a test would not be a ``Motion`` to
the extension.  So before enabling the extension, :func:`share_core` imports every core
module under its plain name and enters the same module objects in ``sys.modules`` under
the extension's names too; the extension's ``from ..painanim import pipeline`` then finds
them there and loads nothing.  Nothing else is patched: no import hook, no module
renamed, the core's own relative imports see the plain names.  ``test_one_core.py``
checks that each core file is loaded once and that the extension uses those objects.
``tools/blender_env.py`` does the same for the tools.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
from pathlib import Path

import pytest
from clips import MOCAP, REPO, SAMPLES, mocap  # noqa: F401  (test files import these from here)
from core_alias import share_core

# Must be set before bpy is first imported anywhere in this process.
_USER_DIR = tempfile.mkdtemp(prefix="painanim_user_")
os.environ["BLENDER_USER_RESOURCES"] = _USER_DIR

# The core is importable as the plain package ``painanim`` from the repo root.
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

REPO_MODULE = "painanim_dev"
ADDON_MODULE = f"bl_ext.{REPO_MODULE}.painanim"


def all_bvh_files():
    files = sorted(MOCAP.glob("*/*.bvh")) + sorted(SAMPLES.glob("*.bvh"))
    assert files, f"no BVH files found under {MOCAP} or {SAMPLES}"
    return files


class _Blender:
    """What the ``bl`` fixture hands a test: bpy, the enabled add-on module, helpers."""

    def __init__(self, bpy, module):
        self.bpy = bpy
        self.module = module
        self.module_name = ADDON_MODULE

    def sub(self, name):
        """A submodule of the enabled extension, e.g. ``bl.sub("operators.keys")``."""
        import importlib

        return importlib.import_module(f"{ADDON_MODULE}.{name}")


def _raise(exc):
    raise exc


@pytest.fixture(scope="session")
def _blender_session():
    import bpy  # first: it puts Blender's script modules (addon_utils) on sys.path

    import addon_utils

    repo_parent = Path(tempfile.mkdtemp(prefix="painanim_repo_"))
    (repo_parent / "painanim").symlink_to(REPO, target_is_directory=True)
    repo = bpy.context.preferences.extensions.repos.new(
        name=REPO_MODULE, module=REPO_MODULE, custom_directory=str(repo_parent), source="USER")
    share_core(ADDON_MODULE)  # before the extension is imported: see the module docstring
    mod = addon_utils.enable(ADDON_MODULE, default_set=True, handle_error=_raise)
    assert mod is not None, "the extension did not enable"
    yield _Blender(bpy, mod)
    # Unregister before exit: bpy 4.5 hangs at exit with classes still registered.
    addon_utils.disable(ADDON_MODULE, default_set=True, handle_error=_raise)
    if hasattr(bpy.types, "PAINANIM_PT_main"):
        # read_homefile can drop the add-on from the preferences' list while its
        # classes stay registered; unregister them directly then.
        mod.unregister()
    bpy.context.preferences.extensions.repos.remove(repo)
    shutil.rmtree(repo_parent, ignore_errors=True)


@pytest.fixture
def bl(_blender_session):
    bpy = _blender_session.bpy
    bpy.ops.wm.read_homefile(use_empty=True)
    return _blender_session


def pytest_sessionfinish(session, exitstatus):
    shutil.rmtree(_USER_DIR, ignore_errors=True)
