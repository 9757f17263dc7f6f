"""Fixtures for the tests that run INSIDE real Blender 5.2 (tools/real_blender/run.sh).

These tests are collected by pytest running in Blender's own Python (``blender -b
--python tools/real_blender/bl_pytest.py -- tests``), against the extension zip installed
with ``blender --command extension install-file`` into a throw-away HOME.  The bpy-module
run of ``make test`` ignores this folder; nothing here imports ``bpy`` or the extension
at import time, only inside fixtures, so collecting it elsewhere costs nothing.

A feature that is missing makes its test FAIL (``require_operator``), never skip: the
acceptance test must not pass because something was not there.
"""

from __future__ import annotations

import importlib
import os
from pathlib import Path

import pytest

MODULE = os.environ.get("PAINANIM_EXT_MODULE", "bl_ext.user_default.painanim")
SAMPLES = Path(os.environ.get("PAINANIM_SAMPLES", Path(__file__).resolve().parents[2] / "sample_bvh"))
TOL = 1e-4  # of the figure's height, as in the bpy-module tests


def sample_files():
    files = sorted(SAMPLES.glob("*.bvh"))
    assert files, f"no sample clips in {SAMPLES}"
    return files


def operator_exists(bpy, idname: str) -> bool:
    mod, _, name = idname.partition(".")
    try:
        getattr(getattr(bpy.ops, mod), name).get_rna_type()
        return True
    except (KeyError, AttributeError):
        return False


def require_operator(bpy, idname: str):
    """Fail (not skip) when the extension does not provide ``idname``."""
    assert operator_exists(bpy, idname), (
        f"bpy.ops.{idname} is not registered by the installed extension {MODULE}: "
        "the real-Blender acceptance test needs it")


@pytest.fixture(scope="session")
def bpy():
    import bpy as _bpy

    # The PyPI bpy module has an empty binary_path; the real program knows its executable.
    assert _bpy.app.binary_path, "these tests must run inside the real Blender binary, not the bpy module"
    assert _bpy.app.version >= (5, 2, 0), f"expected Blender 5.2 LTS or newer, got {_bpy.app.version_string}"
    return _bpy


@pytest.fixture(scope="session")
def ext(bpy):
    """The installed extension's package (``bl_ext.user_default.painanim``)."""
    assert MODULE in bpy.context.preferences.addons, (
        f"{MODULE} is not enabled; enabled: {[a.module for a in bpy.context.preferences.addons]}")
    return importlib.import_module(MODULE)


@pytest.fixture(scope="session")
def core(ext):
    """The numpy core as shipped inside the installed extension."""
    pkg = importlib.import_module(f"{MODULE}.painanim")
    for sub in ("bvh", "space", "motion", "quat"):
        importlib.import_module(f"{MODULE}.painanim.{sub}")
    return pkg


@pytest.fixture(autouse=True)
def empty_file(request):
    """Each test that asks for Blender starts from an empty file (the extension stays enabled)."""
    if "bpy" not in request.fixturenames:
        yield
        return
    bpy = request.getfixturevalue("bpy")
    bpy.ops.wm.read_homefile(use_empty=True)
    yield


def evaluated_heads(bpy, ob, frames, names):
    """World positions (F, J, 3) of the named bones' heads, evaluated by the depsgraph."""
    import numpy as np

    scene = bpy.context.scene
    out = np.empty((len(frames), len(names), 3))
    for i, f in enumerate(frames):
        scene.frame_set(int(f))
        dg = bpy.context.evaluated_depsgraph_get()
        ev = ob.evaluated_get(dg)
        mw = np.array(ev.matrix_world)
        for j, n in enumerate(names):
            pb = ev.pose.bones.get(n)
            assert pb is not None, f"{ob.name} has no bone {n!r}"
            out[i, j] = mw[:3, :3] @ np.array(pb.head) + mw[:3, 3]
    return out
