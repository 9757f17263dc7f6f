"""painanim.bvh (reader, writer) and the Motion's forward kinematics.

The reference for every pose is written here and shares no code with the package: a
whitespace tokenizer that reads the hierarchy and channel values, and a per-frame FK
with 4x4 matrices built from the channel values in the order the file lists them
(Blender's importer rules: position channels of any joint replace its OFFSET, a missing
position axis is 0).  Fixtures are tiny BVH texts written to ``tmp_path``; the real
clips are every file in tests/data/ and sample_bvh/.
"""

from __future__ import annotations

import functools
import itertools
import re
import warnings
from pathlib import Path

import numpy as np
import pytest
from clips import MOCAP, SAMPLES, clip_warnings, read_clip

from painanim import bvh, quat
from painanim.motion import Motion, Skeleton

REAL_FILES = sorted(MOCAP.glob("*/*.bvh")) + sorted(SAMPLES.glob("*.bvh"))
ORDERS = ["".join(p) for p in itertools.permutations("XYZ")]


def test_the_real_clips_are_there():
    # The parametrised tests below would silently shrink without them.
    assert len(sorted(MOCAP.glob("*/*.bvh"))) >= 7, MOCAP
    assert len(sorted(SAMPLES.glob("*.bvh"))) >= 2, SAMPLES


# --------------------------------------------------------------------------------------
# Independent reference: tokenizer + 4x4 FK
# --------------------------------------------------------------------------------------
def _axis_matrix(axis, deg):
    a = np.radians(deg)
    c, s = np.cos(a), np.sin(a)
    m = np.eye(4)
    i, j = {"X": (1, 2), "Y": (2, 0), "Z": (0, 1)}[axis]
    m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
    return m


class Ref:
    """What a BVH says, read token by token (no line logic at all)."""

    def __init__(self, text):
        tok = text.split()
        self.names, self.parents, self.offsets, self.channels, self.end = [], [], [], [], {}
        k = 0
        assert tok[k].upper() == "HIERARCHY"
        k += 1
        stack = []
        while tok[k].upper() != "MOTION":
            w = tok[k].upper()
            if w in ("ROOT", "JOINT"):
                k += 1
                start = k
                while tok[k] != "{":
                    k += 1
                self.names.append("_".join(tok[start:k]))
                self.parents.append(stack[-1] if stack else -1)
                assert tok[k + 1].upper() == "OFFSET"
                self.offsets.append([float(x) for x in tok[k + 2:k + 5]])
                assert tok[k + 5].upper() == "CHANNELS"
                n = int(tok[k + 6])
                self.channels.append([c.lower() for c in tok[k + 7:k + 7 + n]])
                stack.append(len(self.names) - 1)
                k += 7 + n
            elif w == "END":
                assert tok[k + 2] == "{" and tok[k + 3].upper() == "OFFSET" and tok[k + 7] == "}"
                self.end[stack[-1]] = np.array([float(x) for x in tok[k + 4:k + 7]])
                k += 8
            elif w == "}":
                stack.pop()
                k += 1
            else:
                raise AssertionError(f"reference tokenizer: unexpected {tok[k]!r}")
        assert tok[k + 1].lower() == "frames:" and tok[k + 4].lower() == "time:"
        self.declared = int(tok[k + 2])
        self.frame_time = float(tok[k + 5])
        ncol = sum(len(c) for c in self.channels)
        self.values = np.array(tok[k + 6:], dtype=float).reshape(-1, ncol)

    def fk(self, row):
        """World 4x4 matrix of every joint for one frame of channel values."""
        world = []
        col = 0
        for j, chans in enumerate(self.channels):
            vals = row[col:col + len(chans)]
            col += len(chans)
            t = np.array(self.offsets[j], dtype=float)
            if any(c.endswith("position") for c in chans):
                t = np.zeros(3)
            rot = np.eye(4)
            for c, v in zip(chans, vals):
                if c.endswith("position"):
                    t["xyz".index(c[0])] = v
                else:
                    rot = rot @ _axis_matrix(c[0].upper(), v)
            local = rot.copy()
            local[:3, 3] = t
            p = self.parents[j]
            world.append(local if p < 0 else world[p] @ local)
        return np.stack(world)


def ref_of(path):
    return Ref(Path(path).read_text())


def assert_pose_matches_reference(motion, ref, frames, tol):
    pos, rot = motion.forward_kinematics()
    ends = motion.end_site_positions((pos, rot))
    R = quat.to_matrix(rot)
    worst = 0.0
    for f in frames:
        W = ref.fk(ref.values[f])
        worst = max(worst, np.abs(pos[f] - W[:, :3, 3]).max(), np.abs(R[f] - W[:, :3, :3]).max())
        for j, e in ref.end.items():
            worst = max(worst, np.abs(ends[f, j] - (W[j, :3, :3] @ e + W[j, :3, 3])).max())
    assert worst < tol, worst
    return worst


# --------------------------------------------------------------------------------------
# Synthetic fixtures
# --------------------------------------------------------------------------------------
def build_bvh(joints, rows, frame_time="0.0333333", declared=None, nl="\n", ind="\t", fmt="%.6f"):
    """A BVH text.  ``joints``: (name, parent, offset, channels, end_site or None)."""
    out = ["HIERARCHY"]
    kids = {i: [k for k, jt in enumerate(joints) if jt[1] == i] for i in range(len(joints))}

    def emit(j, d):
        name, parent, off, chans, end = joints[j]
        out.append(ind * d + ("ROOT " if parent < 0 else "JOINT ") + name)
        out.append(ind * d + "{")
        out.append(ind * (d + 1) + "OFFSET %s %s %s" % tuple(off))
        out.append(ind * (d + 1) + f"CHANNELS {len(chans)} " + " ".join(chans))
        for k in kids[j]:
            emit(k, d + 1)
        if end is not None:
            out.extend([ind * (d + 1) + "End Site", ind * (d + 1) + "{",
                        ind * (d + 2) + "OFFSET %s %s %s" % tuple(end), ind * (d + 1) + "}"])
        out.append(ind * d + "}")

    emit(0, 0)
    rows = np.atleast_2d(rows)
    out += ["MOTION", f"Frames: {len(rows) if declared is None else declared}", f"Frame Time: {frame_time}"]
    out += [" ".join(fmt % v for v in r) for r in rows]
    return nl.join(out) + nl


ROT = {o: [f"{a}rotation" for a in o] for o in ORDERS}
POS = ["Xposition", "Yposition", "Zposition"]

# Every rotation order once, a non-root joint with 6 channels, a joint whose channels
# interleave rotations and positions, a position axis left out, a branch, End Sites.
MIXED = [
    ("Hips", -1, (1.0, 2.0, 3.0), POS + ROT["ZXY"], None),
    ("J_XYZ", 0, (0.0, 10.0, 0.0), ROT["XYZ"], None),
    ("J_XZY", 1, (0.0, 8.0, 1.0), ROT["XZY"], None),
    ("J_YXZ", 2, (2.0, 7.0, 0.0), ROT["YXZ"], (0.0, 3.0, 0.0)),
    ("J_YZX", 0, (-4.0, -1.0, 0.5), ROT["YZX"], None),
    ("J_ZYX", 4, (0.0, -9.0, 0.0), ["Zposition", "Yposition", "Xposition"] + ROT["ZYX"], None),
    ("J_mix", 5, (0.0, -8.0, 2.0), ["Yrotation", "Xposition", "Zrotation", "Yposition", "Xrotation"]
     + ["Zposition"], (0.0, 0.0, 4.0)),
    ("J_noX", 6, (1.0, 1.0, 1.0), ["Zposition", "Xrotation", "Yposition", "Zrotation", "Xposition",
                                   "Yrotation"], (0.5, 0.0, 0.0)),
]


def n_channels(joints):
    return sum(len(j[3]) for j in joints)


def random_rows(rng, joints, n):
    rows = []
    for _ in range(n):
        r = []
        for _name, _p, _off, chans, _e in joints:
            r += [rng.uniform(-20, 20) if c.endswith("position") else rng.uniform(-179, 179) for c in chans]
        rows.append(r)
    return np.array(rows)


def write(tmp_path, name, content):
    p = tmp_path / name
    if isinstance(content, str):
        p.write_bytes(content.encode("utf-8"))
    else:
        p.write_bytes(content)
    return p


def read_quiet(path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning expected from a well-formed file
        return bvh.read(path)


# --------------------------------------------------------------------------------------
# Reader on synthetic files
# --------------------------------------------------------------------------------------
def test_every_rotation_order_mixed_with_3_and_6_channel_joints(tmp_path):
    rng = np.random.default_rng(1)
    text = build_bvh(MIXED, random_rows(rng, MIXED, 12))
    path = write(tmp_path, "mixed.bvh", text)
    m = read_quiet(path)
    sk = m.skeleton
    assert sk.names == [j[0] for j in MIXED]
    assert sk.parents.tolist() == [j[1] for j in MIXED]
    assert sk.rot_orders == ["ZXY", "XYZ", "XZY", "YXZ", "YZX", "ZYX", "YZX", "XZY"]
    assert sk.position_channels.tolist() == [True, False, False, False, False, True, True, True]
    assert np.array_equal(sk.offsets, [j[2] for j in MIXED])
    assert np.isnan(sk.end_sites[0]).all() and np.array_equal(sk.end_sites[3], [0, 3, 0])
    assert m.num_frames == 12 and m.fps == 30.0
    assert (m.up, m.unit, m.name) == ("Y", "file", "mixed")
    assert m.rotations.shape == (12, 8, 4) and m.translations.shape == (12, 8, 3)
    assert np.abs(np.linalg.norm(m.rotations, axis=-1) - 1).max() < 1e-14
    ref = Ref(text)
    assert_pose_matches_reference(m, ref, range(12), 1e-12)
    # Joints without position channels keep their OFFSET as translation ...
    assert np.array_equal(m.translations[:, 1], np.tile(MIXED[1][2], (12, 1)))
    # ... and with them, the channel values replace it (not added to it).
    vals = ref.values
    col = n_channels(MIXED[:5])
    assert np.array_equal(m.translations[:, 5], vals[:, [col + 2, col + 1, col]])


@pytest.mark.parametrize("order", ORDERS)
def test_single_joint_rotation_order_means_listed_order(tmp_path, order):
    # One joint, one frame per axis: the listed order must be the composition order.
    joints = [("Root", -1, (0, 0, 0), ROT[order], (0.0, 1.0, 0.0))]
    rows = np.array([[30.0, 45.0, 60.0], [0.0, 90.0, 0.0], [-120.0, -90.0, 170.0]])
    m = read_quiet(write(tmp_path, "o.bvh", build_bvh(joints, rows)))
    assert m.skeleton.rot_orders == [order]
    for f, r in enumerate(rows):
        expect = _axis_matrix(order[0], r[0]) @ _axis_matrix(order[1], r[1]) @ _axis_matrix(order[2], r[2])
        assert np.abs(quat.to_matrix(m.rotations[f, 0]) - expect[:3, :3]).max() < 1e-14


def test_three_channel_root_and_position_only_joint(tmp_path):
    joints = [("Root", -1, (5, 6, 7), ROT["XYZ"], None),
              ("Slider", 0, (1, 0, 0), POS, (0, 1, 0)),  # positions, no rotation
              ("Partial", 1, (1, 2, 3), ["Xposition", "Zposition", "Yrotation"], (0, 1, 0))]
    rows = np.array([[10, 20, 30, 0.5, 0.25, -2, 7, 8, 45], [0, 0, 0, 1, 2, 3, -7, -8, -45]], dtype=float)
    m = read_quiet(write(tmp_path, "p.bvh", build_bvh(joints, rows)))
    assert m.skeleton.position_channels.tolist() == [False, True, True]
    assert m.skeleton.rot_orders[1] == ""
    assert np.array_equal(m.rotations[:, 1], np.tile([1.0, 0, 0, 0], (2, 1)))
    assert np.array_equal(m.translations[:, 0], [[5, 6, 7], [5, 6, 7]])
    assert np.array_equal(m.translations[:, 1], rows[:, 3:6])
    # A position axis the joint does not list reads as 0, not as its OFFSET.
    assert np.array_equal(m.translations[:, 2], [[7, 0, 8], [-7, 0, -8]])
    assert_pose_matches_reference(m, Ref(build_bvh(joints, rows)), range(2), 1e-12)


def base_text():
    joints = [("Hips", -1, (0, 0, 0), POS + ROT["ZXY"], None),
              ("Chest", 0, (0, 10, 0), ROT["XYZ"], (0, 5, 0)),
              ("Leg", 0, (3, -10, 0), ROT["YZX"], (0, -5, 1))]
    rows = np.array([[0.001, 25.0, -3.5, 10, 20, 30, 1, 2, 3, -4, -5, -6],
                     [0.5, 25.5, -3.0, 11, 21, 31, 2, 3, 4, -5, -6, -7],
                     [1.0, 26.0, -2.5, 12, 22, 32, 3, 4, 5, -6, -7, -8]])
    return build_bvh(joints, rows, fmt="%.10g")


def _same_motion(a, b):
    assert a.skeleton.names == b.skeleton.names
    assert np.array_equal(a.skeleton.parents, b.skeleton.parents)
    assert np.array_equal(a.skeleton.offsets, b.skeleton.offsets)
    assert np.array_equal(a.skeleton.end_sites, b.skeleton.end_sites, equal_nan=True)
    assert a.skeleton.rot_orders == b.skeleton.rot_orders
    assert np.array_equal(a.translations, b.translations)
    assert np.array_equal(a.rotations, b.rotations)
    assert a.fps == b.fps


def _with_blank_lines(text):
    lines = text.split("\n")
    out = ["", "   "]
    for i, ln in enumerate(lines):
        out.append(ln)
        if i % 3 == 0:
            out.append("\t \t")  # whitespace-only lines count as blank
        if i % 4 == 1:
            out.append("")
    return "\n".join(out) + "\n\n\n"


WHITESPACE_VARIANTS = {
    "tabs_and_spaces": lambda t: t.replace("\t", " \t  ").replace(" ", "\t "),
    "spaces_only": lambda t: t.replace("\t", "    "),
    "crlf": lambda t: t.replace("\n", "\r\n"),
    "lone_cr": lambda t: t.replace("\n", "\r"),
    "no_final_newline": lambda t: t.rstrip("\n"),
    "blank_lines": _with_blank_lines,
    "blank_lines_crlf": lambda t: _with_blank_lines(t).replace("\n", "\r\n"),
    "exponents": lambda t: t.replace("0.001 ", "1e-3 ").replace(" 25 ", " 2.5E+01 ").replace(" 26 ", " 2.6e1 ")
    .replace("0.0333333", "3.33333E-02").replace("OFFSET 0 10 0", "OFFSET 0e0 1.0E+01 -0.0"),
    "trailing_spaces": lambda t: t.replace("\n", "  \t\n"),
    "lower_case_keywords": lambda t: t.replace("HIERARCHY", "hierarchy").replace("MOTION", "motion")
    .replace("Frame Time:", "frame time:").replace("End Site", "end site").replace("rotation", "ROTATION"),
}


@pytest.mark.parametrize("variant", sorted(WHITESPACE_VARIANTS))
def test_layout_variants_read_the_same_motion(tmp_path, variant):
    text = base_text()
    plain = read_quiet(write(tmp_path, "plain.bvh", text))
    changed = WHITESPACE_VARIANTS[variant](text)
    assert changed != text
    other = read_quiet(write(tmp_path, f"{variant}.bvh", changed))
    _same_motion(plain, other)
    assert plain.num_frames == 3
    assert plain.translations[0, 0, 0] == 0.001 and plain.translations[0, 0, 1] == 25.0


def test_parse_accepts_str_and_bytes():
    text = base_text()
    a = bvh.parse(text)
    b = bvh.parse(text.encode())
    _same_motion(a, b)


@pytest.mark.parametrize("encoding", ["utf-8-sig", "utf-16", "utf-16-be"])
def test_byte_order_marks_are_read(tmp_path, encoding):
    """Windows tools write a UTF-8 byte-order mark, or UTF-16 with one; Blender's own
    importer stops at the first ("\\ufeffHIERARCHY").  CRLF line ends with it."""
    text = base_text().replace("Chest", "Brust_\u00e4").replace("\n", "\r\n")
    data = text.encode(encoding)
    if encoding == "utf-16-be":
        data = b"\xfe\xff" + data
    m = read_quiet(write(tmp_path, "bom.bvh", data))
    _same_motion(m, bvh.parse(text))
    assert m.skeleton.names[1] == "Brust_\u00e4"


def test_two_root_blocks_are_two_figures(tmp_path):
    """Several ROOTs (multi-actor captures), read as Blender's importer reads them: the
    second root is a joint without a parent after the first figure's joints; FK places
    each figure from its own root; a write reads back the same."""
    from bvh_fixtures import two_figures

    m = bvh.parse(two_figures())
    sk = m.skeleton
    assert sk.names == ["Hips", "Chest", "Hips2", "Chest2"]
    assert list(sk.parents) == [-1, 0, -1, 2]
    assert list(sk.position_channels) == [True, False, True, False]
    pos = m.world_positions()
    np.testing.assert_allclose(pos[:, 0], [[0, 90, 0], [1, 90, 0], [2, 91, 0]], atol=1e-12)
    np.testing.assert_allclose(pos[:, 2], [[50, 80, 0], [52, 80, 1], [54, 81, 2]], atol=1e-12)
    # Chest2 sits 10 above Hips2, turned by Hips2's rotation (Z -30, X 0, Y 10).
    r = quat.from_euler(np.radians([-30.0, 0.0, 10.0]), "ZXY")
    np.testing.assert_allclose(pos[0, 3], pos[0, 2] + quat.rotate(r, [0, 10, 0]), atol=1e-12)
    path = tmp_path / "two.bvh"
    bvh.write(m, path)
    back = bvh.read(path)
    assert back.skeleton.names == sk.names and list(back.skeleton.parents) == list(sk.parents)
    np.testing.assert_allclose(back.world_positions(), pos, atol=1e-9)
    with pytest.raises(bvh.BvhError, match="inside a block, found ROOT"):
        bvh.parse(two_figures().replace("\tJOINT Chest2", "ROOT Nested", 1))


def test_latin1_joint_name_and_utf8_name(tmp_path):
    t = base_text().replace("Chest", "Brust_\u00e4")
    m1 = read_quiet(write(tmp_path, "u.bvh", t.encode("utf-8")))
    m2 = read_quiet(write(tmp_path, "l.bvh", t.encode("latin-1")))
    assert m1.skeleton.names[1] == m2.skeleton.names[1] == "Brust_\u00e4"


@pytest.mark.parametrize("declared", [0, 2, 5, 1000])
def test_frame_count_that_disagrees_with_the_data(tmp_path, declared):
    text = base_text().replace("Frames: 3", f"Frames: {declared}")
    path = write(tmp_path, "count.bvh", text)
    with pytest.warns(bvh.BvhWarning, match=rf"Frames: {declared}\b.*3 frame lines"):
        m = bvh.read(path)
    assert m.num_frames == 3  # the data wins
    assert len(m.warnings) == 1 and "count.bvh" in m.warnings[0]
    got = []
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # with a report callable nothing goes to warnings
        m2 = bvh.read(path, report=lambda kind, msg: got.append((kind, msg)))
    assert got == [({"WARNING"}, m.warnings[0])]
    assert m2.num_frames == 3


def test_matching_frame_count_warns_nothing(tmp_path):
    got = []
    m = read_quiet(write(tmp_path, "ok.bvh", base_text()))
    bvh.read(tmp_path / "ok.bvh", report=lambda kind, msg: got.append(msg))
    assert got == [] and m.warnings == []


def test_duplicate_joint_names_are_made_unique_as_blender_does(tmp_path):
    joints = [("Arm", -1, (0, 0, 0), POS + ROT["ZXY"], None),
              ("Arm", 0, (0, 1, 0), ROT["ZXY"], None),
              ("Arm", 1, (0, 1, 0), ROT["ZXY"], None),
              ("Arm.001", 0, (1, 0, 0), ROT["ZXY"], None),  # a literal name already taken
              ("Arm", 3, (1, 0, 0), ROT["ZXY"], (1, 0, 0))]
    rows = np.zeros((2, n_channels(joints)))
    m = read_quiet(write(tmp_path, "dup.bvh", build_bvh(joints, rows)))
    # io_anim_bvh: name in nodes -> "%s.%03d" % (name, i) for the first free i.
    assert m.skeleton.names == ["Arm", "Arm.001", "Arm.002", "Arm.001.001", "Arm.003"]
    assert m.skeleton.parents.tolist() == [-1, 0, 1, 0, 3]


def test_names_with_spaces_are_joined_with_underscores(tmp_path):
    text = base_text().replace("JOINT Chest", "JOINT Upper  Chest\tLeft").replace("ROOT Hips", "ROOT My Hips")
    m = read_quiet(write(tmp_path, "sp.bvh", text))
    assert m.skeleton.names == ["My_Hips", "Upper_Chest_Left", "Leg"]


# --------------------------------------------------------------------------------------
# Bad input: each raises BvhError naming the file, the 1-based line and what was expected
# --------------------------------------------------------------------------------------
GOOD = (
    "HIERARCHY\n"                                                            # 1
    "ROOT Hips\n"                                                            # 2
    "{\n"                                                                    # 3
    "\tOFFSET 0 0 0\n"                                                       # 4
    "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"  # 5
    "\tJOINT Chest\n"                                                        # 6
    "\t{\n"                                                                  # 7
    "\t\tOFFSET 0 10 0\n"                                                    # 8
    "\t\tCHANNELS 3 Zrotation Xrotation Yrotation\n"                         # 9
    "\t\tEnd Site\n"                                                         # 10
    "\t\t{\n"                                                                # 11
    "\t\t\tOFFSET 0 5 0\n"                                                   # 12
    "\t\t}\n"                                                                # 13
    "\t}\n"                                                                  # 14
    "}\n"                                                                    # 15
    "MOTION\n"                                                               # 16
    "Frames: 3\n"                                                            # 17
    "Frame Time: 0.0333333\n"                                                # 18
    "0 90 0 0 0 0 10 0 0\n"                                                  # 19
    "1 90 0 5 0 0 20 0 0\n"                                                  # 20
    "2 90 0 9 0 0 30 0 0\n"                                                  # 21
)
L = GOOD.split("\n")


def _cut_after_line(n):
    return "\n".join(L[:n]) + "\n"


def _replace_line(n, new):
    lines = list(L)
    lines[n - 1] = new
    return "\n".join(lines)


BAD = {
    # name: (content, line, words that must appear in the message)
    "empty": ("", 1, ["expected hierarchy", "end of the file"]),
    "only_blank_lines": ("\n  \n\t\n", 4, ["expected hierarchy"]),
    "binary_png": (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", 3, ["binary"]),
    "binary_after_cr_lines": (b"HIERARCHY\rROOT Hips\r{\r\x00\x01\x02", 4, ["binary"]),
    "binary_in_motion": (GOOD.encode().replace(b"1 90 0 5", b"1 90\x00\x00 5"), 20, ["binary"]),
    "binary_junk_without_nul": (bytes(range(0x80, 0x100)) * 3, 1, ["expected hierarchy"]),
    "not_a_bvh": ("<html><body>404</body></html>\n", 1, ["expected hierarchy", "<html>"]),
    "truncated_after_joint_offset": (_cut_after_line(8), 9, ["expected channels", "end of the file"]),
    "truncated_mid_offset_line": (_cut_after_line(7) + "\t\tOFFSET 0 1", 8, ["offset of chest", "3 numbers"]),
    "truncated_mid_channels_line": (_cut_after_line(8) + "\t\tCHANNELS 3 Zrotation Xrot", 9, ["channel"]),
    "truncated_before_frame_time": (_cut_after_line(17), 18, ["frame time", "end of the file"]),
    "truncated_mid_motion_line": (_cut_after_line(20) + "2 90 0 9 0", 21, ["9 numbers", "found 5"]),
    "truncated_mid_number": (_cut_after_line(20) + "2 90 0 9 0 0 30 0 1.5e", 21, ["number", "'1.5e'"]),
    "non_numeric_motion": (_replace_line(20, "1 90 0 5 x 0 20 0 0"), 20, ["expected a number", "'x'"]),
    "non_numeric_offset": (_replace_line(8, "\t\tOFFSET 0 ten 0"), 8, ["expected a number", "'ten'"]),
    "non_numeric_frames": (_replace_line(17, "Frames: many"), 17, ["integer", "'many'"]),
    "non_numeric_frame_time": (_replace_line(18, "Frame Time: fast"), 18, ["number", "'fast'"]),
    "channels_3_with_two_names": (_replace_line(9, "\t\tCHANNELS 3 Zrotation Xrotation"), 9,
                                  ["expected 3 channel names", "found 2"]),
    "channels_count_not_a_number": (_replace_line(9, "\t\tCHANNELS x Zrotation"), 9, ["channel count"]),
    "channels_4": (_replace_line(9, "\t\tCHANNELS 4 Zrotation Xrotation Yrotation Xposition"), 9, ["3 or 6"]),
    "unknown_channel": (_replace_line(9, "\t\tCHANNELS 3 Zrotation Wrotation Yrotation"), 9, ["'wrotation'"]),
    "repeated_rotation_axis": (_replace_line(9, "\t\tCHANNELS 3 Zrotation Zrotation Yrotation"), 9, ["twice"]),
    "motion_line_too_few": (_replace_line(20, "1 90 0 5 0 0 20 0"), 20, ["9 numbers", "found 8"]),
    "motion_line_too_many": (_replace_line(21, "2 90 0 9 0 0 30 0 0 7"), 21, ["9 numbers", "found 10"]),
    # One short line and one long line: the total is right, the frames are not.
    "motion_lines_short_and_long": (_replace_line(21, "2 90 0 9 0 0 30 0 0 0")
                                    .replace("1 90 0 5 0 0 20 0 0", "1 90 0 5 0 0 20 0"), 20, ["found 8"]),
    "missing_motion_at_end": (_cut_after_line(15), 16, ["expected motion", "end of the file"]),
    "missing_motion_keyword": (GOOD.replace("MOTION\n", ""), 16, ["expected root or motion", "'frames:'"]),
    "motion_inside_open_block": (GOOD.replace("\t}\n}\nMOTION", "\t}\nMOTION"), 15, ["'}'", "motion"]),
    "zero_frames": (_cut_after_line(18).replace("Frames: 3", "Frames: 0"), 19, ["at least one frame"]),
    "no_frame_lines": (_cut_after_line(18), 19, ["at least one frame"]),
    "nan_in_motion": (_replace_line(20, "1 90 0 5 nan 0 20 0 0"), 20, ["finite"]),
    "inf_in_motion": (_replace_line(21, "2 90 0 9 0 0 -inf 0 0"), 21, ["finite"]),
    "huge_overflows_to_inf": (_replace_line(19, "0 90 0 0 0 0 1e400 0 0"), 19, ["finite"]),
    "nan_in_offset": (_replace_line(12, "\t\t\tOFFSET 0 NaN 0"), 12, ["finite", "end site"]),
    "zero_frame_time": (_replace_line(18, "Frame Time: 0"), 18, ["positive"]),
    "negative_frame_time": (_replace_line(18, "Frame Time: -0.01"), 18, ["positive"]),
    "missing_frame_time": (GOOD.replace("Frame Time: 0.0333333\n", ""), 18, ["frame time", "'0 90"]),
    "missing_offset": (GOOD.replace("\t\tOFFSET 0 10 0\n", ""), 8, ["expected offset", "chest"]),
    "missing_brace": (GOOD.replace("\tJOINT Chest\n\t{\n", "\tJOINT Chest\n"), 7, ["'{'"]),
    "joint_inside_end_site": (GOOD.replace("\t\t\tOFFSET 0 5 0\n", "\t\t\tOFFSET 0 5 0\n\t\t\tJOINT X\n"), 13,
                              ["closing the end site"]),
    "root_inside_a_joint": (GOOD.replace("\tJOINT Chest", "\tROOT Chest", 1), 6, ["inside a block", "root"]),
    # Line counting: CRLF and lone CR files, and a form feed that is not a line end.
    "crlf_error_line": (_replace_line(20, "1 90 0 5 x 0 20 0 0").replace("\n", "\r\n"), 20, ["'x'"]),
    "lone_cr_error_line": (_replace_line(20, "1 90 0 5 x 0 20 0 0").replace("\n", "\r"), 20, ["'x'"]),
    "form_feed_is_not_a_line_end": (_replace_line(20, "1 90 0 5 x 0 20 0 0")
                                    .replace("OFFSET 0 0 0", "OFFSET 0 0 0\x0c"), 20, ["'x'"]),
    "blank_lines_counted": (_replace_line(20, "1 90 0 5 x 0 20 0 0").replace("MOTION\n", "\n\nMOTION\n\n"), 23,
                            ["'x'"]),
}


def test_bad_fixture_lines_are_where_the_comments_say():
    assert L[8] == "\t\tCHANNELS 3 Zrotation Xrotation Yrotation" and L[19].startswith("1 90")
    assert len(L) == 22 and L[21] == ""
    bvh.parse(GOOD)  # the unbroken fixture reads


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_input_raises_bvherror_with_file_line_and_expectation(tmp_path, name):
    content, line, words = BAD[name]
    path = write(tmp_path, f"{name}.bvh", content)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bvh.BvhWarning)
        with pytest.raises(bvh.BvhError) as info:
            bvh.read(path)
    err = info.value
    assert isinstance(err, ValueError)
    assert err.path == str(path)
    assert err.line == line, (err.line, str(err))
    msg = str(err)
    assert msg.startswith(f"{path}, line {line}: "), msg
    assert "expected" in err.message
    for w in words:
        assert w.lower() in msg.lower(), (w, msg)


def test_parse_error_names_a_placeholder_without_a_path():
    with pytest.raises(bvh.BvhError) as info:
        bvh.parse("HIERARCHY\n")
    assert info.value.path == "<bvh>" and info.value.line == 2


def test_missing_file_is_an_oserror(tmp_path):
    with pytest.raises(FileNotFoundError):
        bvh.read(tmp_path / "nope.bvh")


def test_numbers_python_reads_but_numpy_does_not_still_read(tmp_path):
    # float("1_0") is 10.0; Blender's importer uses float(), so the file is readable.
    m = bvh.parse(GOOD.replace("2 90 0 9 0 0 30 0 0", "2 90 0 9 0 0 3_0 0 0"))
    assert m.num_frames == 3
    assert np.allclose(quat.to_euler(m.rotations[2, 1], "ZXY"), np.radians([30, 0, 0]))


# --------------------------------------------------------------------------------------
# Real files
# --------------------------------------------------------------------------------------
# From tests/data/*/SOURCES.md (checked against each file's header and data lines):
# joints, frames (data lines), fps, End Sites.
FACTS = {
    "cmu_131_01_start_walk_stop": (31, 994, 120.0, 7),
    "walk_cmu_131_01": (31, 994, 120.0, 7),
    "boxing_hit_stagger_fall_getup": (21, 3070, 100.0, 5),
    "reaction_boxing_hit_fall_getup": (21, 3070, 100.0, 5),
    "bandai_d2_walk_normal": (22, 273, 30.0, 5),
    "bandai_d2_walk_exhausted": (22, 289, 30.0, 5),
    "bandai_d1_walk_tired": (22, 247, 30.0, 5),
    "bandai_d2_wave_right_hand": (22, 187, 30.0, 5),
    "bandai_d1_byebye_wave": (22, 121, 30.0, 5),
    # Frame Time: 0.033333 (printed rounded): 30 fps.
    "fallAndGetUp3_subject1": (22, 3066, 30.0, 5),
    "push1_subject2": (22, 3066, 30.0, 5),
}


@functools.cache
def real(path):
    """(the shared read of the file, the BvhWarnings that read issued, its 4x4 reference)."""
    return read_clip(path), clip_warnings(path), ref_of(path)


@pytest.mark.parametrize("path", REAL_FILES, ids=lambda p: p.stem)
def test_real_file_reads_as_the_file_states(path):
    m, warned, ref = real(path)
    joints, frames, fps, ends = FACTS[path.stem]
    assert len(m.skeleton) == joints and m.num_frames == frames and m.fps == fps
    assert int(np.sum(~np.isnan(m.skeleton.end_sites[:, 0]))) == ends
    assert (m.up, m.unit) == ("Y", "file")
    assert m.skeleton.names == ref.names and m.skeleton.parents.tolist() == ref.parents
    assert np.array_equal(m.skeleton.offsets, ref.offsets)
    assert len(ref.values) == frames
    assert abs(1.0 / ref.frame_time - fps) < 1e-3 * fps
    if ref.declared != frames:  # boxing: header 3069, 3070 lines
        assert len(warned) == 1 and f"Frames: {ref.declared}" in warned[0] and str(frames) in warned[0]
    else:
        assert warned == []
    # Every 10th frame against the 4x4 reference (all frames are in the FK test).
    assert_pose_matches_reference(m, ref, range(0, frames, 10), 1e-9 * m.figure_height())


def test_real_file_quirks_from_sources():
    cmu, _, _ = real(MOCAP / "cmu" / "cmu_131_01_start_walk_stop.bvh")
    assert set(cmu.skeleton.rot_orders) == {"ZYX", "ZXY"}  # mixed orders
    assert cmu.skeleton.rot_orders[cmu.skeleton.index("Hips")] == "ZYX"
    assert cmu.skeleton.rot_orders[cmu.skeleton.index("LeftShoulder")] == "ZXY"
    assert cmu.skeleton.position_channels.sum() == 1 and cmu.hips_index() == 0
    band, _, _ = real(MOCAP / "bandai" / "bandai_d2_walk_normal.bvh")
    assert band.skeleton.position_channels.all()  # 6 channels on every joint
    assert band.skeleton.names[:2] == ["joint_Root", "Hips"] and band.hips_index() == 1
    assert np.ptp(band.translations[:, 0], axis=0).max() == 0.0  # joint_Root never moves
    assert np.ptp(band.translations[:, 1], axis=0).max() > 100.0  # Hips walks


# --------------------------------------------------------------------------------------
# Forward kinematics
# --------------------------------------------------------------------------------------
def test_vectorised_fk_equals_per_frame_matrix_fk_on_every_frame_of_the_cmu_walk():
    m, _, ref = real(MOCAP / "cmu" / "cmu_131_01_start_walk_stop.bvh")
    worst = assert_pose_matches_reference(m, ref, range(m.num_frames), 1e-9)
    assert worst < 1e-9
    pos, rot = m.forward_kinematics()
    assert pos.shape == (994, 31, 3) and rot.shape == (994, 31, 4)
    assert np.array_equal(m.world_positions(), pos)
    assert np.array_equal(m.world_rotations(), rot)
    assert np.array_equal(m.root_positions(), pos[:, 0])


def test_vectorised_fk_equals_matrix_fk_with_six_channel_joints():
    m, _, ref = real(MOCAP / "bandai" / "bandai_d1_walk_tired.bvh")
    assert_pose_matches_reference(m, ref, range(0, m.num_frames, 3), 1e-9)


def test_bone_lengths_equal_rest_lengths_on_every_frame():
    m, _, _ = real(MOCAP / "cmu" / "cmu_131_01_start_walk_stop.bvh")
    pos = m.world_positions()
    par = m.skeleton.parents
    lengths = np.linalg.norm(pos[:, 1:] - pos[:, par[1:]], axis=-1)
    rest = m.skeleton.bone_lengths()[1:]
    assert np.abs(lengths - rest).max() < 1e-9
    names = m.skeleton.names
    assert rest[names.index("LHipJoint") - 1] == 0 and rest[names.index("RHipJoint") - 1] == 0
    assert np.all(rest[[names.index(n) - 1 for n in ("LeftHip", "LeftKnee", "LeftAnkle")]] > 1.0)
    # Bandai: position channels are the bones; they equal the OFFSETs to the file's
    # printed precision, except the Hips which carry the walk.
    b, _, _ = real(MOCAP / "bandai" / "bandai_d2_walk_exhausted.bvh")
    bp = b.world_positions()
    bl = np.linalg.norm(bp[:, 2:] - bp[:, b.skeleton.parents[2:]], axis=-1)
    assert np.abs(bl - np.linalg.norm(b.translations[:, 2:], axis=-1)).max() < 1e-9
    assert np.abs(bl - b.skeleton.bone_lengths()[2:]).max() < 1e-4


def test_fk_does_not_mutate_and_frames_take_copy():
    m, _, _ = real(MOCAP / "bandai" / "bandai_d1_byebye_wave.bvh")
    t0, r0 = m.translations.copy(), m.rotations.copy()
    m.forward_kinematics()
    m.end_site_positions()
    m.figure_height()
    assert np.array_equal(m.translations, t0) and np.array_equal(m.rotations, r0)
    part = m.frames(10, 20)
    assert part.num_frames == 10 and np.array_equal(part.rotations, m.rotations[10:20])
    part.rotations[:] = 0
    assert np.array_equal(m.rotations, r0)
    tk = m.take([5, 1, 5])
    assert np.array_equal(tk.world_positions(), m.world_positions()[[5, 1, 5]])
    cp = m.copy()
    cp.skeleton.offsets[:] = 0
    cp.translations[:] = 0
    assert np.array_equal(m.translations, t0) and not np.all(m.skeleton.offsets == 0)


# --------------------------------------------------------------------------------------
# Writer
# --------------------------------------------------------------------------------------
def assert_round_trip(m, path, pos_tol=1e-6):
    before_t, before_r = m.translations.copy(), m.rotations.copy()
    bvh.write(m, path)
    assert np.array_equal(m.translations, before_t) and np.array_equal(m.rotations, before_r)
    back = read_quiet(path)
    a, b = m.skeleton, back.skeleton
    assert b.names == a.names and np.array_equal(b.parents, a.parents)
    assert np.abs(b.offsets - a.offsets).max() <= 1e-9 * max(1.0, np.abs(a.offsets).max())
    assert np.array_equal(np.isnan(b.end_sites), np.isnan(a.end_sites))
    assert np.array_equal(b.position_channels, a.position_channels)
    assert back.num_frames == m.num_frames and abs(back.fps - m.fps) < 1e-9 * m.fps
    p1, g1 = m.forward_kinematics()
    p2, g2 = back.forward_kinematics()
    dp = np.abs(p1 - p2).max()
    # Rotations as rotations: q and -q are equal.
    dq = 1.0 - np.abs(np.sum(g1 * g2, axis=-1)).min()
    dl = 1.0 - np.abs(np.sum(m.rotations * back.rotations, axis=-1)).min()
    assert dp < pos_tol, dp
    assert dq < 1e-12 and dl < 1e-12, (dq, dl)
    e1, e2 = m.end_site_positions((p1, g1)), back.end_site_positions((p2, g2))
    ok = ~np.isnan(e1)
    assert np.abs(e1[ok] - e2[ok]).max() < pos_tol
    return back, dp


@pytest.mark.parametrize("path", REAL_FILES, ids=lambda p: p.stem)
def test_write_then_read_gives_the_same_motion_for_every_real_file(tmp_path, path):
    m, _, _ = real(path)
    back, dp = assert_round_trip(m, tmp_path / "out.bvh")
    assert back.skeleton.rot_orders == m.skeleton.rot_orders
    assert back.skeleton.channel_layout == m.skeleton.channel_layout
    assert back.warnings == []  # the written frame count is right


@pytest.mark.parametrize("middle", [90.0, -90.0, 89.99999, -89.999999, 90.0 - 1e-9])
def test_write_round_trip_at_and_next_to_gimbal_lock(tmp_path, middle):
    # Long bones (100 units) so a rotation error of 1e-8 would already show.
    rng = np.random.default_rng(7)
    joints = [(n, p, tuple(100.0 * np.asarray(o) / max(1e-9, np.linalg.norm(o)) if p >= 0 else o), c, e)
              for n, p, o, c, e in MIXED]
    joints = [(n, p, o, c, (0.0, 100.0, 0.0) if e is not None else None) for n, p, o, c, e in joints]
    rows = random_rows(rng, joints, 6)
    col = 0
    for _name, _p, _o, chans, _e in joints:
        rot_cols = [col + i for i, c in enumerate(chans) if c.endswith("rotation")]
        rows[:, rot_cols[1]] = middle  # the middle angle of this joint's order
        col += len(chans)
    path = write(tmp_path, "gimbal.bvh", build_bvh(joints, rows, fmt="%.12g"))
    m = read_quiet(path)
    assert_pose_matches_reference(m, ref_of(path), range(6), 1e-9)
    # 1e-6 is what 10 significant digits in the file allow on 100-unit bones; the old
    # to_euler (2e-7 rad off next to gimbal lock) missed it by 20x.
    back, dp = assert_round_trip(m, tmp_path / "again.bvh", pos_tol=1e-6)
    # What is written is what the reader's reference tokenizer sees: same poses.
    assert_pose_matches_reference(back, ref_of(tmp_path / "again.bvh"), range(6), 1e-9)


def test_write_motion_built_in_code(tmp_path):
    rng = np.random.default_rng(3)
    skel = Skeleton(["Root", "Spine", "Head", "Arm"], [-1, 0, 1, 1],
                    [[0, 90, 0], [0, 10, 0], [0, 20, 0], [15, 5, 0]],
                    end_sites=[[np.nan] * 3, [np.nan] * 3, [0, 8, 0], [10, 0, 0]])
    F = 9
    t = np.broadcast_to(skel.offsets, (F, 4, 3)).copy()
    t[:, 0] += rng.normal(size=(F, 3)) * 30
    r = quat.normalize(rng.normal(size=(F, 4, 4)))
    m = Motion(skel, t, r, fps=24.0, name="made")
    back, _ = assert_round_trip(m, tmp_path / "made.bvh")
    assert back.fps == 24.0
    assert back.skeleton.rot_orders == ["ZXY"] * 4  # the default when none is stated
    text = (tmp_path / "made.bvh").read_text()
    assert re.search(r"ROOT Root\n\{\n\tOFFSET 0 90 0\n\tCHANNELS 6 Xposition Yposition Zposition "
                     r"Zrotation Xrotation Yrotation\n", text)
    assert "Frames: 9\nFrame Time: 0.04166666667\n" in text


def test_write_keeps_the_files_channel_order(tmp_path):
    rng = np.random.default_rng(4)
    src = write(tmp_path, "mixed.bvh", build_bvh(MIXED, random_rows(rng, MIXED, 4)))
    m = read_quiet(src)
    bvh.write(m, tmp_path / "w.bvh")
    assert Ref((tmp_path / "w.bvh").read_text()).channels == Ref(src.read_text()).channels
    assert_round_trip(m, tmp_path / "w2.bvh")
