"""Reaction clips on the skeletons users bring, built from the real clips in tests/data.

``as_mixamo(motion)`` writes a motion as Mixamo writes its BVH exports: every joint
named ``mixamorig:<Name>``, six channels on every joint (``Xposition Yposition Zposition
Zrotation Xrotation Yrotation``), a ``HeadTop_End`` joint, two eye joints, a tab after
``Frames:``.  ``mirrored(motion)`` is the clip reflected left/right (left and right joints
swap names, the body's lateral axis is negated), as a left-handed performer's take.

Nothing is stored: the derived clips exist only in memory and in pytest's tmp dirs (the
LaFAN1 licence allows verbatim copies only).
"""

from __future__ import annotations

import numpy as np

from painanim import bvh, quat
from painanim.motion import Motion, Skeleton

# The names the shared clips use, to Mixamo's (the boxing clip's; LaFAN1 already uses
# Mixamo's names but for its toes).  Joints not listed keep their name.
MIXAMO_NAMES = {
    "Ab": "Spine", "Chest": "Spine1",
    "LeftCollar": "LeftShoulder", "LeftShoulder": "LeftArm", "LeftElbow": "LeftForeArm", "LeftWrist": "LeftHand",
    "RightCollar": "RightShoulder", "RightShoulder": "RightArm", "RightElbow": "RightForeArm",
    "RightWrist": "RightHand",
    "LeftHip": "LeftUpLeg", "LeftKnee": "LeftLeg", "LeftAnkle": "LeftFoot", "LeftToes": "LeftToeBase",
    "RightHip": "RightUpLeg", "RightKnee": "RightLeg", "RightAnkle": "RightFoot", "RightToes": "RightToeBase",
}
LAFAN_NAMES = {"LeftToe": "LeftToeBase", "RightToe": "RightToeBase"}


def mixamo_name(names: list, name: str) -> str:
    """The Mixamo name of joint ``name`` of a skeleton with joint names ``names``."""
    table = MIXAMO_NAMES if "LeftCollar" in names else LAFAN_NAMES
    return "mixamorig:" + table.get(name, name)
ZXY_LAYOUT = [0, 1, 2, 5, 3, 4]  # Xposition Yposition Zposition Zrotation Xrotation Yrotation


def _axes(motion: Motion) -> tuple:
    """The clip's up, forward and lateral (left-handed or not, any of X/Y/Z) axis indices."""
    up = "XYZ".index(motion.up)
    fwd = "XYZ".index(motion.forward.lstrip("-"))
    return up, fwd, 3 - up - fwd


def _head_offsets(motion: Motion, head: int) -> tuple:
    """Rest offsets (head frame = the file's axes at rest) of HeadTop_End and the eyes."""
    skel = motion.skeleton
    up, fwd, lat = _axes(motion)
    h = motion.figure_height()
    top = skel.end_sites[head].copy()
    if np.isnan(top).any() or np.linalg.norm(top) < 1e-9:
        top = np.zeros(3)
        top[up] = 0.11 * h
    eye = np.zeros(3)
    eye[up], eye[fwd] = 0.045 * h, 0.05 * h
    left, right = eye.copy(), eye.copy()
    left[lat], right[lat] = 0.018 * h, -0.018 * h
    return top, left, right


def mixamo_motion(motion: Motion) -> Motion:
    """``motion`` on a Mixamo-named skeleton with HeadTop_End and eye joints (identity
    rotations) and six channels on every joint; does not mutate ``motion``."""
    skel = motion.skeleton
    names = [mixamo_name(skel.names, n) for n in skel.names]
    head = skel.names.index("Head")
    top, eye_l, eye_r = _head_offsets(motion, head)
    extra = [("HeadTop_End", top), ("LeftEye", eye_l), ("RightEye", eye_r)]
    J, F = len(skel), motion.num_frames
    end_sites = skel.end_sites.copy()
    end_sites[head] = np.nan
    new_ends = np.full((len(extra), 3), np.nan)
    new_ends[0] = top * 0.5  # Mixamo ends HeadTop_End with an End Site of its own
    skeleton = Skeleton(
        names=names + ["mixamorig:" + n for n, _ in extra],
        parents=np.concatenate((skel.parents, [head] * len(extra))),
        offsets=np.concatenate((skel.offsets, [o for _, o in extra])),
        end_sites=np.concatenate((end_sites, new_ends)),
        rot_orders=["ZXY"] * (J + len(extra)),
        position_channels=np.ones(J + len(extra), dtype=bool),
        channel_layout=[list(ZXY_LAYOUT)] * (J + len(extra)))
    translations = np.concatenate((motion.translations, np.broadcast_to(
        np.array([o for _, o in extra]), (F, len(extra), 3))), axis=1)
    rotations = np.concatenate((motion.rotations, quat.identity((F, len(extra)))), axis=1)
    return motion.replace(skeleton=skeleton, translations=translations, rotations=rotations,
                          name=(motion.name or "clip") + "_mixamo")


def as_mixamo(motion: Motion, path) -> Motion:
    """Write :func:`mixamo_motion` of ``motion`` to ``path`` the way Mixamo formats its
    files (tab after ``Frames:``) and return the clip read back from it."""
    bvh.write(mixamo_motion(motion), path)
    text = path.read_text().replace("Frames: ", "Frames:\t", 1)
    path.write_text(text)
    return bvh.read(path)


def _swap_side(name: str) -> str:
    """The other side's name: the words Left/Right (``LeftUpLeg``, ``mixamorig:RightHand``) or a
    side suffix (``Foot_L``, ``hand.R``); other names unchanged."""
    for a, b in (("Left", "Right"), ("Right", "Left")):
        if a in name:
            return name.replace(a, b)
    for a, b in (("_L", "_R"), ("_R", "_L"), (".L", ".R"), (".R", ".L")):
        if name.endswith(a):
            return name[:-2] + b
    return name


def mirrored(motion: Motion) -> Motion:
    """``motion`` reflected across its sagittal plane: the lateral axis is negated in
    offsets, end sites, translations and rotations (a reflection ``M`` turns a rotation
    ``R`` into ``M R M``), and every Left/Right (or ``_L``/``_R``) joint takes the other side's name.  Does
    not mutate ``motion``."""
    _, _, lat = _axes(motion)
    flip = np.ones(3)
    flip[lat] = -1.0
    skel = motion.skeleton
    qflip = np.concatenate(([1.0], -flip))  # (w, x, y, z) -> keep the axis reflected, negate the others
    skeleton = Skeleton(names=[_swap_side(n) for n in skel.names], parents=skel.parents.copy(),
                        offsets=skel.offsets * flip, end_sites=skel.end_sites * flip,
                        rot_orders=list(skel.rot_orders), position_channels=skel.position_channels.copy(),
                        channel_layout=skel.channel_layout)
    return motion.replace(skeleton=skeleton, translations=motion.translations * flip,
                          rotations=motion.rotations * qflip, name=(motion.name or "clip") + "_mirrored")
