"""The real mocap clips the tests read, each read once per session.

The clips live in ``tests/data/<source>/`` (cmu, assimp, bandai, lafan1): byte-identical
copies of public captures, each folder with a SOURCES.md giving where each file comes
from, its facts and its licence.  They are test data only: ``blender_manifest.toml``
keeps ``tests/`` out of the extension zip, and the LaFAN1 (CC BY-NC-ND 4.0) and Bandai
(CC BY-NC 4.0) takes must never be copied into ``sample_bvh/``.  Nothing here reads
outside the repository.

Numpy only (never imports bpy), so core tests and ``conftest.py`` can both use it.
``read_clip`` hands every caller the same cached ``Motion``: the tests check that the
code under test does not mutate its inputs, so sharing one read is safe.
"""

from __future__ import annotations

import warnings
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MOCAP = REPO / "tests" / "data"
SAMPLES = REPO / "sample_bvh"

_CACHE = {}  # resolved path -> (Motion, BvhWarning messages issued while reading it)


def mocap(rel: str) -> Path:
    """The path of a test clip, ``rel`` being relative to ``MOCAP``; it must exist."""
    p = MOCAP / rel
    assert p.exists(), f"missing test clip {p}"
    return p


def _load(rel_or_path):
    path = MOCAP / rel_or_path  # an absolute path stays as it is
    assert path.exists(), f"missing mocap clip {path}"
    key = path.resolve()
    if key not in _CACHE:
        from painanim import bvh  # here, so importing this module needs no painanim on sys.path

        with warnings.catch_warnings(record=True) as caught:
            # The boxing clip's header says 3069 frames, the file has 3070 lines: record the
            # warning (test_bvh checks it) instead of letting it out.
            warnings.simplefilter("always", bvh.BvhWarning)
            motion = bvh.read(path)
        ours = [w for w in caught if issubclass(w.category, bvh.BvhWarning)]
        for w in caught:  # anything else goes on as if it had not been caught
            if not issubclass(w.category, bvh.BvhWarning):
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)
        _CACHE[key] = (motion, [str(w.message) for w in ours])
    return _CACHE[key]


def read_clip(rel_or_path):
    """The Motion of a clip (a path relative to ``MOCAP``, or a ``Path``), read once.

    ``BvhWarning`` from the read is silenced; the same Motion object is returned every time.
    """
    return _load(rel_or_path)[0]


def clip_warnings(rel_or_path):
    """The ``BvhWarning`` messages :mod:`warnings` received when the clip was read."""
    return list(_load(rel_or_path)[1])
