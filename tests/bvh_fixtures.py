"""Tiny BVH texts for tests: one valid two-joint clip and the malformed variants."""

GOOD = """HIERARCHY
ROOT Hips
{
\tOFFSET 0 0 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Chest
\t{
\t\tOFFSET 0 10 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tEnd Site
\t\t{
\t\t\tOFFSET 0 5 0
\t\t}
\t}
}
MOTION
Frames: 2
Frame Time: 0.033333
0 90 0 0 0 0 10 0 0
1 90 0 5 0 0 20 0 0
"""

# name -> (text or bytes, 1-based line the error must name)
BAD = {
    "empty": ("", 1),
    "binary": (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", 3),
    "truncated_hierarchy": (GOOD.split("JOINT Chest")[0], 7),
    "truncated_motion": (GOOD.rsplit(" ", 3)[0] + "\n", 20),
    "non_numeric": (GOOD.replace("1 90 0 5", "1 90 x 5"), 20),
    "wrong_channel_count": (GOOD.replace("CHANNELS 3 Zrotation Xrotation Yrotation",
                                         "CHANNELS 3 Zrotation Xrotation"), 9),
    "missing_motion": (GOOD.split("MOTION")[0], 16),
    "zero_frames": (GOOD.split("0 90 0 0")[0].replace("Frames: 2", "Frames: 0"), 19),
    "nan": (GOOD.replace("1 90 0 5", "1 90 nan 5"), 20),
}


def odd_skeleton(frames=240, seed=0, with_two_axis_joint=False):
    """A BVH text unlike any file in tests/data: a branching skeleton with one joint per
    rotation order, position channels on a child (in Z X Y order), a joint with no
    channels, zero-length and sideways bones, End Sites on every leaf, large random
    angles and a root spinning three turns.  ``with_two_axis_joint`` adds a joint with
    only two rotation channels (Blender's importer cannot read those; ours fills the
    third axis with 0)."""
    import numpy as np

    rng = np.random.default_rng(seed)
    orders = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]
    lines = ["HIERARCHY", "ROOT Pelvis", "{", "\tOFFSET 3 95 -4",
             "\tCHANNELS 6 Zposition Xposition Yposition Yrotation Zrotation Xrotation"]
    ncols = 6

    def joint(name, offset, channels, depth, children=(), end=None):
        nonlocal ncols
        ind = "\t" * depth
        out = [f"{ind}JOINT {name}", ind + "{", f"{ind}\tOFFSET {offset[0]} {offset[1]} {offset[2]}",
               f"{ind}\tCHANNELS {len(channels)}" + "".join(" " + c for c in channels)]
        ncols += len(channels)
        for child in children:
            out += child(depth + 1)
        if end is not None:
            out += [f"{ind}\tEnd Site", ind + "\t{", f"{ind}\t\tOFFSET {end[0]} {end[1]} {end[2]}", ind + "\t}"]
        out.append(ind + "}")
        return out

    rot = lambda order: [f"{a}rotation" for a in order]  # noqa: E731

    def chain(k, depth):
        if k == len(orders):
            return joint("Tip", (0, 0, 0), rot("ZXY"), depth, end=(0, 4, 2))
        return joint(f"Spine{orders[k]}", ((-1) ** k * 2.0, 9.0 - k, 0.5 * k), rot(orders[k]), depth,
                     children=[lambda d, k=k: chain(k + 1, d)])

    lines += chain(0, 1)
    extra = [lambda d: joint("Slider", (0, 0, 0), rot("YXZ"), d, end=(5, 0, 0))]
    if with_two_axis_joint:
        extra.append(lambda d: joint("Hinge", (0, -3, 1), ["Zrotation", "Xposition", "Xrotation"], d,
                                     end=(0, -6, 0)))
    lines += joint("LegL", (8, -2, 0), ["Zposition", "Xposition", "Yposition"] + rot("XZY"), 1,
                   children=[lambda d: joint("KneeL", (0, -40, 1), rot("ZYX"), d, end=(0, -42, 3))])
    lines += joint("LegR", (-8, -2, 0), [], 1,
                   children=[lambda d: joint("KneeR", (0, -40, -1), rot("YZX"), d, children=extra,
                                             end=(0, -42, 3))])
    lines.append("}")
    t = np.linspace(0.0, 1.0, frames)[:, None]
    walk = np.cumsum(rng.normal(0.0, 6.0, (frames, ncols)), axis=0)
    values = np.clip(walk, -178.0, 178.0) + 40.0 * np.sin(9.0 * t + rng.uniform(0, 6, ncols))
    values[:, :3] = rng.normal(0.0, 5.0, 3) + 20.0 * np.sin(4.0 * t + rng.uniform(0, 6, 3))
    values[:, 3] = 1080.0 * t[:, 0] - 540.0          # root Y rotation: three turns
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.04"]
    lines += [" ".join(f"{v:.5f}" for v in row) for row in values]
    return "\n".join(lines) + "\n"


def two_figures():
    """Two figures in one file (two ROOT blocks, as multi-actor captures are written):
    the second's root is offset and turns the other way."""
    head, _, _ = GOOD.partition("MOTION")
    first = head.split("HIERARCHY\n")[1]
    second = (first.replace("ROOT Hips", "ROOT Hips2").replace("JOINT Chest", "JOINT Chest2")
              .replace("\tOFFSET 0 0 0", "\tOFFSET 30 0 5", 1))
    rows = ["0 90 0 0 0 0 10 0 0 50 80 0 -30 0 10 0 20 5",
            "1 90 0 5 0 0 20 0 0 52 80 1 -35 5 10 0 25 5",
            "2 91 0 10 5 0 30 5 0 54 81 2 -40 5 15 5 30 0"]
    return "HIERARCHY\n" + first + second + "MOTION\nFrames: 3\nFrame Time: 0.033333\n" + "\n".join(rows) + "\n"
