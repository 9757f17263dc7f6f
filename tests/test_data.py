"""tests/data: every clip is listed in its folder's SOURCES.md and is still the verbatim copy.

The clips are copies of public captures (LaFAN1 is "no derivatives"); a checkout that
converted their line ends or an edit would change their size or git blob id.
"""

from __future__ import annotations

import hashlib
import re

from clips import MOCAP, SAMPLES

FOLDERS = ("cmu", "assimp", "bandai", "lafan1")


def _blob_id(data: bytes) -> str:
    """The id ``git hash-object`` gives a file with these bytes."""
    return hashlib.sha1(b"blob %d\0" % len(data) + data).hexdigest()


def test_each_folder_has_its_sources_and_only_listed_clips():
    assert sorted(p.name for p in MOCAP.iterdir() if p.is_dir()) == sorted(FOLDERS)
    for folder in FOLDERS:
        sources = (MOCAP / folder / "SOURCES.md").read_text(encoding="utf-8")
        assert "## Terms" in sources, folder
        clips = sorted((MOCAP / folder).glob("*.bvh"))
        assert clips, folder
        for clip in clips:
            row = [line for line in sources.splitlines() if line.startswith(f"| `{clip.name}` |")]
            assert len(row) == 1, f"{clip.name} has no row in {folder}/SOURCES.md"
            size = int(re.search(r"\| (\d+) bytes \|", row[0]).group(1))
            assert clip.stat().st_size == size, clip.name


def test_lafan1_takes_are_the_published_blobs():
    sources = (MOCAP / "lafan1" / "SOURCES.md").read_text(encoding="utf-8")
    for clip in sorted((MOCAP / "lafan1").glob("*.bvh")):
        data = clip.read_bytes()
        assert data.count(b"\r\n") == data.count(b"\n") > 0  # CRLF kept
        row = next(line for line in sources.splitlines() if line.startswith(f"| `{clip.name}` |"))
        assert f"`{_blob_id(data)}`" in row, clip.name


def test_the_non_commercial_clips_are_not_shipped_as_samples():
    shipped = {_blob_id(p.read_bytes()) for p in SAMPLES.glob("*.bvh")}
    for folder in ("bandai", "lafan1"):
        for clip in (MOCAP / folder).glob("*.bvh"):
            assert _blob_id(clip.read_bytes()) not in shipped, clip.name
