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
