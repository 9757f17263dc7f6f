"""painanim.bvh on hostile input: frame times out of range, denormal and huge numbers,
NaN and infinity, thousands of duplicate names, deep nesting, files whose motion would
outgrow them.  Every input is made in code; every refusal must be a ``BvhError`` naming
the file, the line and what was expected."""

from __future__ import annotations

import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from test_bvh import GOOD  # the same valid two-joint clip (its lines are numbered there)

from painanim import bvh


def with_line(n, new):
    lines = GOOD.split("\n")
    lines[n - 1] = new
    return "\n".join(lines)


def refused(tmp_path, text, line, *words, name="hard.bvh"):
    """Read ``text`` from a file; assert a BvhError at ``line`` naming the file and ``words``."""
    path = tmp_path / name
    path.write_bytes(text.encode() if isinstance(text, str) else text)
    with pytest.raises(bvh.BvhError) as info:
        bvh.read(path, report=lambda kind, msg: None)
    err = info.value
    msg = str(err)
    assert err.path == str(path) and err.line == line, msg
    assert msg.startswith(f"{path}, line {line}: expected "), msg
    for w in words:
        assert w.lower() in msg.lower(), (w, msg)
    assert len(msg) < len(str(path)) + 300, msg  # a bad token is quoted, never pasted whole
    return msg


def finite_read(text):
    """The Motion of ``text``, with every array it has and its world positions finite."""
    m = bvh.parse(text, report=lambda kind, msg: None)
    pos, rot = m.forward_kinematics()
    ends = m.end_site_positions((pos, rot))
    has = ~np.isnan(m.skeleton.end_sites[:, 0])
    for a in (m.translations, m.rotations, m.skeleton.offsets, pos, rot, ends[:, has]):
        assert np.isfinite(a).all()
    assert np.isfinite(pos.astype(np.float32)).all()  # Blender keeps coordinates in float32
    return m


def test_the_fixture_reads_and_its_lines_are_where_the_comments_say():
    assert GOOD.split("\n")[17] == "Frame Time: 0.0333333" and GOOD.split("\n")[19].startswith("1 90")
    assert finite_read(GOOD).fps == 30.0


# --------------------------------------------------------------------------------------
# Frame Time: 1e-4 .. 10 seconds
# --------------------------------------------------------------------------------------
@pytest.mark.parametrize("value", ["1e-310", "5e-324", "2.2250738585072014e-308", "1e-300", "9.9e-5", "0.00001",
                                   "10.000001", "11", "1e5", "1e9", "1e300", "1.7976931348623157e308",
                                   "0", "-0", "-0.0333"])
def test_a_frame_time_outside_the_range_is_refused_with_the_value_and_range(tmp_path, value):
    # 1e-310 and 5e-324 (denormal) made 1 / frame_time infinite and round() raise OverflowError.
    msg = refused(tmp_path, with_line(18, f"Frame Time: {value}"), 18, "frame time", value, "0.0001", "10 seconds")
    assert "positive" in msg


@pytest.mark.parametrize("value", ["nan", "-inf", "Infinity", "1e400"])
def test_a_frame_time_that_is_not_finite_is_refused(tmp_path, value):
    refused(tmp_path, with_line(18, f"Frame Time: {value}"), 18, "finite", "frame time")


@pytest.mark.parametrize("value, fps", [("0.0001", 10000.0), ("1e-4", 10000.0), ("10", 0.1), ("10.0", 0.1),
                                        ("0.0083333", 120.0), ("1_0", 0.1)])
def test_frame_times_at_the_ends_of_the_range_read(value, fps):
    assert finite_read(with_line(18, f"Frame Time: {value}")).fps == fps


# --------------------------------------------------------------------------------------
# Numbers: offsets and positions within +-1e7 file units, everything finite
# --------------------------------------------------------------------------------------
HUGE_OFFSETS = {
    # (line, new line, words)
    "root_offset_1e308": (4, "\tOFFSET 1e308 0 0", ["offset of hips", "1e308", "1e+07"]),
    "joint_offset_1e308": (8, "\t\tOFFSET 0 1e308 0", ["offset of chest", "1e308", "file units"]),
    "joint_offset_max_float": (8, "\t\tOFFSET 0 0 -1.7976931348623157e308", ["offset of chest", "-1.797"]),
    "joint_offset_just_over": (8, "\t\tOFFSET 10000000.000001 0 0", ["offset of chest", "10000000.000001"]),
    "end_site_1e308": (12, "\t\t\tOFFSET 0 1e308 0", ["end site offset", "1e308"]),
    "end_site_1e9": (12, "\t\t\tOFFSET 0 -1e9 0", ["end site offset", "-1e9"]),
    "offset_inf": (8, "\t\tOFFSET 0 inf 0", ["finite", "offset of chest", "inf"]),
    "offset_minus_infinity": (4, "\tOFFSET -Infinity 0 0", ["finite", "offset of hips"]),
    "offset_overflows_to_inf": (4, "\tOFFSET 0 0 1e999", ["finite", "offset of hips", "1e999"]),
    "end_site_nan": (12, "\t\t\tOFFSET nan 0 0", ["finite", "end site"]),
}


@pytest.mark.parametrize("case", sorted(HUGE_OFFSETS))
def test_an_offset_too_large_or_not_finite_is_refused_at_its_line(tmp_path, case):
    line, new, words = HUGE_OFFSETS[case]
    refused(tmp_path, with_line(line, new), line, *words)


HUGE_CHANNELS = {
    # (line, new motion line, words): columns 1-3 are the Hips positions
    "x_position_1e308": (20, "1e308 90 0 5 0 0 20 0 0", ["column 1 (hips xposition)", "1e+308", "1e+07"]),
    "y_position_max_float": (19, "0 1.7976931348623157e308 0 0 0 0 10 0 0", ["column 2 (hips yposition)"]),
    "z_position_minus_1e8": (21, "2 90 -1e8 9 0 0 30 0 0", ["column 3 (hips zposition)", "-1e+08"]),
    "position_nan": (19, "nan 90 0 0 0 0 10 0 0", ["finite", "column 1 (hips xposition)", "nan"]),
    "position_inf": (20, "1 inf 0 5 0 0 20 0 0", ["finite", "column 2"]),
    "rotation_nan": (21, "2 90 0 NaN 0 0 30 0 0", ["finite", "column 4 (hips zrotation)"]),
    "rotation_minus_inf": (20, "1 90 0 5 0 0 -inf 0 0", ["finite", "column 7 (chest zrotation)"]),
    "rotation_overflows_to_inf": (19, "0 90 0 0 0 0 10 0 1e400", ["finite", "column 9 (chest yrotation)"]),
    # The slow path (a number numpy does not read) checks the same things.
    "slow_path_position": (20, "1_0 1e9 0 5 0 0 20 0 0", ["column 2 (hips yposition)", "1e+09"]),
    "slow_path_nan": (21, "2_0 90 0 9 0 nan 30 0 0", ["finite", "nan"]),
}


@pytest.mark.parametrize("case", sorted(HUGE_CHANNELS))
def test_a_channel_value_too_large_or_not_finite_is_refused_at_its_line_and_column(tmp_path, case):
    line, new, words = HUGE_CHANNELS[case]
    refused(tmp_path, with_line(line, new), line, *words)


@pytest.mark.parametrize("first_row", ["0 90 0 0 0 0 10 0 0", "0_0 90 0 0 0 0 10 0 0"])  # numpy's path, float()'s
def test_the_first_bad_value_is_the_one_named(first_row):
    text = with_line(19, first_row).replace("1 90 0 5 0 0 20", "1 90 0 5 0 nan 20").replace("2 90 0 9", "1e9 90 0 9")
    with pytest.raises(bvh.BvhError) as info:
        bvh.parse(text)
    assert info.value.line == 20 and "column 6 (hips yrotation)" in str(info.value).lower(), str(info.value)


@pytest.mark.parametrize("root_x", ["1e7", "1_0000000"])  # numpy's path, float()'s
def test_values_at_the_bound_and_any_finite_rotation_read_to_finite_positions(root_x):
    # A 200-joint chain, every offset and the root position at the bound: the world
    # positions (a sum over the chain) stay finite, in float64 and float32.
    n = 200
    lines = ["HIERARCHY", "ROOT r", "{", "OFFSET 1e7 -1e7 1e7", "CHANNELS 6 Xposition Yposition Zposition "
             "Zrotation Xrotation Yrotation"]
    for k in range(n):
        lines += [f"JOINT j{k}", "{", "OFFSET 1e7 1e7 -10000000", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["End Site", "{", "OFFSET -1e7 0 1e7", "}"] + ["}"] * (n + 1)
    rows = [f"{root_x} -1e7 1e7 1e300 -1e300 1.7976931348623157e308 " + " ".join(["1e308 -1e308 5e-324"] * n)]
    text = "\n".join(lines + ["MOTION", "Frames: 1", "Frame Time: 0.01"] + rows) + "\n"
    m = finite_read(text)
    assert len(m.skeleton) == n + 1 and m.translations[0, 0].tolist() == [1e7, -1e7, 1e7]
    assert np.abs(m.world_positions()).max() <= 1e7 * np.sqrt(3) * (n + 2)


def test_denormal_and_tiny_values_read_as_they_are():
    text = with_line(8, "\t\tOFFSET 5e-324 -1e-310 0").replace("2 90 0 9 0 0 30 0 0", "2e-320 90 0 9 5e-324 0 30 0 0")
    m = finite_read(text)
    assert m.skeleton.offsets[1].tolist() == [5e-324, -1e-310, 0.0] and m.translations[2, 0, 0] == 2e-320


# --------------------------------------------------------------------------------------
# Duplicate names: Blender's renaming, in linear time
# --------------------------------------------------------------------------------------
def flat_skeleton(names, channels="CHANNELS 3 Zrotation Xrotation Yrotation"):
    """A root with one child per name (each with ``channels``), one frame of zeros."""
    lines = ["HIERARCHY", "ROOT Root", "{", "OFFSET 0 0 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    for name in names:
        lines += [f"JOINT {name}", "{", "OFFSET 0 1 0", channels, "}"]
    ncol = 3 + (3 * len(names) if channels.split()[1] == "3" else 0)
    lines += ["}", "MOTION", "Frames: 1", "Frame Time: 0.04", " ".join(["0"] * ncol)]
    return "\n".join(lines) + "\n"


def test_twenty_thousand_duplicates_get_blenders_names():
    # A 1 MB file; the renaming used to try every earlier suffix again (292 s for this).
    names = ["J"] * 20_000 + ["J.005", "J", "J.005", "Root"]
    ch = bvh.parse_channels(flat_skeleton(names, "CHANNELS 0"), path="dups.bvh")
    got = ch.skeleton.names
    assert got[:20_001] == ["Root", "J"] + [f"J.{k:03d}" for k in range(1, 20_000)]
    # "J.005" is taken by then: it becomes "J.005.001"; the next "J" takes the first
    # free suffix, 20000; the second "J.005" gets "J.005.002"; "Root" gets "Root.001".
    assert got[20_001:] == ["J.005.001", "J.20000", "J.005.002", "Root.001"]
    assert len(set(got)) == len(got)


class _CountingSet(set):
    """A set that counts membership tests."""

    tests = 0

    def __contains__(self, item):
        self.tests += 1
        return super().__contains__(item)


@pytest.mark.parametrize("pattern", ["all_same", "literal_suffixes_first", "interleaved_bases"])
def test_renaming_tries_a_number_of_names_linear_in_the_joints(pattern):
    n = 5000
    names = {"all_same": ["A"] * n,
             "literal_suffixes_first": [f"A.{k:03d}" for k in range(1, n // 2)] + ["A"] * (n // 2),
             "interleaved_bases": [f"B{k % 7}" if k % 3 else f"B{k % 7}.{k // 3:03d}" for k in range(n)]}[pattern]
    h = bvh._Hierarchy()
    h.taken = _CountingSet()
    given = [h.unique_name(name) for name in names]
    assert len(set(given)) == len(names)
    # The quadratic renaming made n^2 / 2 tries for the first pattern (12.5 million).
    assert h.taken.tests <= 3 * n, h.taken.tests


# --------------------------------------------------------------------------------------
# Size: deep nesting, long tokens, motion that would outgrow its file, memory
# --------------------------------------------------------------------------------------
def test_a_chain_nested_three_thousand_deep_reads():
    n = 3000
    lines = ["HIERARCHY"] + [("ROOT" if k == 0 else "JOINT") + f" j{k}\n{{\nOFFSET 0 1 0\nCHANNELS 3 "
                                                              "Zrotation Xrotation Yrotation" for k in range(n)]
    text = "\n".join(lines + ["}"] * n + ["MOTION", "Frames: 1", "Frame Time: 0.04", " ".join(["1"] * (3 * n))])
    m = finite_read(text + "\n")
    assert m.skeleton.parents.tolist() == list(range(-1, n - 1))


@pytest.mark.parametrize("line, new, words", [
    (17, "Frames: " + "9" * 100_000, ["integer frame count"]),
    (9, "\t\tCHANNELS " + "3" * 100_000 + " Zrotation Xrotation Yrotation", ["channel count"]),
    (9, "\t\tCHANNELS " + "3" * 4000 + " Zrotation Xrotation Yrotation", ["3 or 6", "3333"]),
    (20, "1 90 0 5 0 0 20 0 " + "1" * 500 + "e" + "9" * 100_000, ["finite"]),
    (8, "\t\tOFFSET 0 " + "x" * 100_000 + " 0", ["expected a number", "xxxx"]),
    (7, "\t" + "{" * 100_000, ["'{'", "after joint chest", "{{{{"]),
], ids=["frames", "channel_count", "channel_count_4000_digits", "motion_value", "offset", "brace"])
def test_a_huge_token_is_refused_and_quoted_short(tmp_path, line, new, words):
    refused(tmp_path, with_line(line, new), line, *words)


def test_motion_that_would_outgrow_the_file_is_refused(tmp_path):
    # 3000 joints without channels cost no text per frame: 3000 frames of 3 values
    # would be 9 million joint-frames (500 MB of Motion) from a 120 kB file.
    text = flat_skeleton(["S"] * 3000, "CHANNELS 0").replace("Frames: 1", "Frames: 3000")
    text = text.rsplit("\n", 2)[0] + "\n" + "0 0 0\n" * 3000
    refused(tmp_path, text, text.split("\n").index("Frames: 3000") + 1, "joints x frames", "3001 joints",
            "3000 frames")
    # The same skeleton with a few frames, and many frames of real channels, read.
    assert bvh.parse_channels(flat_skeleton(["S"] * 3000, "CHANNELS 0")).num_frames == 1
    assert bvh.parse_channels(GOOD + "3 90 0 9 0 0 30 0 0\n" * 200_000,
                              report=lambda kind, msg: None).num_frames == 200_003


def _peak(text):
    tracemalloc.start()
    try:
        try:
            bvh.parse_channels(text, path="m.bvh", report=lambda kind, msg: None)
        except bvh.BvhError:
            pass
        return tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()


HEAD = GOOD.split("MOTION")[0] + "MOTION\nFrames: 1\nFrame Time: 0.01\n"


def test_a_real_file_takes_less_than_four_times_its_size_to_read():
    data = (Path(__file__).resolve().parents[1] / "sample_bvh" / "reaction_boxing_hit_fall_getup.bvh").read_bytes()
    assert len(data) > 2_000_000 and _peak(data) < 4 * len(data)


@pytest.mark.parametrize("case", ["frames", "short_lines_after_a_frame", "blank_lines", "one_long_line",
                                  "numbers_numpy_does_not_read", "many_joints"])
def test_memory_stays_a_small_multiple_of_the_text(case):
    # The lines are read one at a time (a list of them cost 57 bytes a line: 20 times a
    # file of blank lines); what stays is the text, the values and the joints.
    row = "0 0 0 0 0 0 0 0 0\n"
    text = {"frames": HEAD + row * 50_000,
            # Once made the reader allocate 500k rows x all columns (200 times the file).
            "short_lines_after_a_frame": HEAD + row + "ab\n" * 100_000,
            "blank_lines": HEAD + "  \n" * 100_000 + row,
            "one_long_line": HEAD + "0 " * 500_000 + "\n",
            "numbers_numpy_does_not_read": HEAD + row.replace("0", "1_0") * 10_000,
            "many_joints": flat_skeleton([f"j{k}" for k in range(5000)])}[case]
    assert _peak(text) < 25 * len(text)
