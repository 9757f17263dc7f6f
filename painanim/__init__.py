"""PainAnim's numpy core: motion data, BVH I/O, kinematics and the paper's tools.

This package never imports ``bpy``, ``mathutils`` or ``bmesh``; it runs under plain
Python with numpy, so every algorithm can be tested in milliseconds.  The Blender side
(``operators/``) converts between these arrays and Blender data at one boundary.

Conventions (the glossary every module follows)
------------------------------------------------
Shapes
    ``F`` frames, ``J`` joints.  Batch functions accept any leading shape ``(...)``.
    ``p``  position, ``(..., 3)``
    ``q``  quaternion, ``(..., 4)``, order **(w, x, y, z)**, unit length
    ``R``  rotation matrix, ``(..., 3, 3)``, acting on column vectors (``R @ v``)
    ``T``  homogeneous matrix, ``(..., 4, 4)``
Frames
    Integers from 0 inside the core; a Motion's frame ``i`` is shown to Blender as
    ``frame_start + i``.
Rotations
    ``Motion.rotations[f, j]`` is joint ``j``'s rotation relative to its parent,
    applied after the joint's rest offset: world rotation
    ``G_j = G_parent(j) * q_j`` and world position
    ``p_j = p_parent(j) + G_parent(j) * t_j`` (``t_j`` = local translation, the rest
    offset unless the joint has position channels).  The rest pose is all-identity, as
    in BVH; an armature's bone rolls live only at the Blender boundary.
Axes and units
    A Motion carries ``up`` ("Y" or "Z") and ``unit`` ("file" for numbers as read, "m"
    after conversion to Blender space).  BVH files are Y up in file units; Blender space
    is Z up, metres.  No algorithm assumes either: they read ``motion.up``.
Mutation
    Public functions return new arrays and Motions; none mutates its inputs unless its
    docstring says so.
"""

__all__ = ["bvh", "quat", "motion", "space", "armature", "pose", "resample", "curves", "anatomy", "blend", "ik",
           "reach", "motiongraph", "roles", "events", "contacts", "retarget", "settings", "pipeline", "report"]
