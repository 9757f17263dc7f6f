"""One core: the modules a core test imports as ``painanim`` are the ones the enabled
extension uses (``conftest.share_core``), and each core file is loaded exactly once."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from clips import REPO, read_clip
from conftest import ADDON_MODULE

import painanim
from painanim import motion, pipeline, retarget, settings


def _core_modules_by_file():
    """{resolved .py path under painanim/: {id of each module object loaded from it}}."""
    core = (REPO / "painanim").resolve()
    by_file = {}
    for m in list(sys.modules.values()):
        f = getattr(m, "__file__", None)
        if f and Path(f).resolve().is_relative_to(core):
            by_file.setdefault(Path(f).resolve(), set()).add(id(m))
    return by_file


def test_the_extension_uses_the_core_the_tests_import(bl):
    assert bl.sub("painanim") is painanim
    assert bl.sub("painanim.pipeline") is pipeline
    assert bl.sub("operators.bake").pipeline is pipeline
    assert bl.sub("operators.bake").PainSettings is settings.PainSettings
    assert bl.sub("operators.nla").Motion is motion.Motion
    prefix = f"{ADDON_MODULE}.painanim"
    ext = {n[len(prefix):]: m for n, m in sys.modules.items() if n == prefix or n.startswith(prefix + ".")}
    plain = {n[len("painanim"):]: m for n, m in sys.modules.items() if n == "painanim" or n.startswith("painanim.")}
    assert ext.keys() == plain.keys() and all(ext[k] is plain[k] for k in ext)
    by_file = _core_modules_by_file()
    assert len(by_file) >= 10 and all(len(ids) == 1 for ids in by_file.values()), by_file


def test_a_motion_from_a_core_test_is_a_motion_to_the_extension(bl):
    walk = read_clip("cmu/cmu_131_01_start_walk_stop.bvh")
    ext_retarget = bl.sub("painanim.retarget")
    assert isinstance(walk, bl.sub("painanim.motion").Motion)
    # The extension's retarget takes the test's Skeleton and Motion as they are (it checks
    # their types): onto its own skeleton, the clip comes back (to rounding).
    on_self = ext_retarget.retarget(walk, walk.skeleton)
    assert ext_retarget is retarget and isinstance(on_self, motion.Motion)
    assert np.abs(on_self.world_positions() - walk.world_positions()).max() < 1e-9 * walk.figure_height()
