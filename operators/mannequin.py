"""A mannequin for an armature: a person-shaped mesh that follows the bones.

Armatures do not render and their bones do not read as a body, so previews, the demo
and the *Add Mannequin* operator give the rig a simple figure: one mesh object made of
capsules, one per body part, each skinned wholly to one bone (a vertex group per bone
and an Armature modifier), parented to the armature.  Parts are found by bone role
(:mod:`painanim.roles`) and sized from the body's rest height ``H``
(:func:`painanim.anatomy.body_height`):

* the head: an ellipsoid (and a nose, to show where the face is) with the hand
  stage's head radius ``r_head``
  (:func:`painanim.anatomy.head_radius`) towards the face and the back, centred
  ``r_head`` above the head joint (where the hand stage puts it, docs/design.md §4), so
  a hand that passes through the head is seen to;
* the torso: a pelvis as wide as the hips, then the spine to the neck widening to the
  chest (about 0.2 ``H`` across, 0.13 ``H`` deep), and a neck;
* the limbs: tapering capsules along every bone from a limb's first joint to its last
  (clavicle, upper arm, forearm; thigh, shin), flat hands and feet, toes.

A rig whose roles cannot be found gets a capsule along every bone instead.  The
mannequin is marked as PainAnim's (an object property), and :func:`find` and
:func:`remove` only look at marked meshes parented to the armature, never at the
user's own.
"""

from __future__ import annotations

import bpy

import numpy as np

from ..painanim import anatomy, roles
from ..painanim.vectors import any_perpendicular, unit
from .rig import rig_from_armature

TAG = "painanim_mannequin"      # object property: the armature's name
SEGMENTS = 16                   # vertices around a capsule
CAP_RINGS = 4                   # rings in each end cap of a capsule

# Colours (linear RGBA) of the three materials: body, head, hands.
COLOURS = {
    "body": (0.42, 0.48, 0.60, 1.0),
    "head": (0.90, 0.70, 0.52, 1.0),
    "hand": (0.62, 0.30, 0.16, 1.0),
}
MATERIALS = tuple(COLOURS)

# Sizes as shares of the body height H.  Radii (side, front-back) at the start and the
# end of a part; see the module docstring.
HEAD_SIDE, HEAD_UP = 0.82, 1.12               # head ellipsoid half-axes over r_head
NECK_R = 0.030
ABDOMEN_R, CHEST_R = (0.082, 0.058), (0.100, 0.066)
PELVIS_R = (0.095, 0.064)
TORSO_CAP = 0.03                              # how far the torso's ends round off
LIMBS = (   # (first role, last role, radius at the first joint, at the last)
    ("clavicle", "upper_arm", 0.026, 0.030),
    ("upper_arm", "forearm", 0.031, 0.025),
    ("forearm", "hand", 0.024, 0.018),
    ("thigh", "shin", 0.050, 0.035),
    ("shin", "foot", 0.034, 0.024),
)
HAND_LENGTH, HAND_WIDTH, HAND_THICK = 0.105, 0.030, 0.014
FOOT_WIDTH, FOOT_HEIGHT, TOE_LENGTH, TOE_HEIGHT = 0.030, 0.024, 0.045, 0.014


def capsule(p0, p1, radii0, radii1, side, cap=None, *, up=None, segments=SEGMENTS, rings=CAP_RINGS) -> tuple:
    """A closed capsule from ``p0`` to ``p1``: ``(vertices (N, 3), quad/tri faces)``.

    ``radii0``/``radii1``: ``(along side, across)`` half-widths at each end; ``side``:
    a direction made normal to the axis (any normal one if it is parallel); ``cap``:
    how far each end cap reaches past its end (default the smaller radius there).  A
    zero-length axis gives an ellipsoid around ``p0`` with its axis along ``up`` and
    ``cap`` its half-height.  Does not mutate its inputs."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    d = axis / length if length > 1e-9 else unit(np.asarray(up if up is not None else (0.0, 0.0, 1.0), float))
    a = np.asarray(side, float) - (np.asarray(side, float) @ d) * d
    a = unit(a) if np.linalg.norm(a) > 1e-9 else any_perpendicular(d[None])[0]
    b = np.cross(d, a)
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    theta = np.linspace(-np.pi / 2, np.pi / 2, 2 * rings + 1)[1:-1]
    ring_defs = []                          # (centre, radii, latitude) bottom to top
    for t in theta[theta <= 0]:
        ring_defs.append((p0, radii0, t, cap if cap is not None else min(radii0)))
    for t in theta[theta >= 0] if length > 1e-9 else theta[theta > 0]:
        ring_defs.append((p1, radii1, t, cap if cap is not None else min(radii1)))
    verts = [p0 - d * (cap if cap is not None else min(radii0))]
    for centre, (ra, rb), t, depth in ring_defs:
        ring = (np.cos(t) * (np.cos(phi)[:, None] * ra * a + np.sin(phi)[:, None] * rb * b)
                + np.sin(t) * depth * d + centre)
        verts.extend(ring)
    verts.append(p1 + d * (cap if cap is not None else min(radii1)))
    n, top = len(ring_defs), len(verts) - 1
    faces = [(0, 1 + (k + 1) % segments, 1 + k) for k in range(segments)]
    for r in range(n - 1):
        lo, hi = 1 + r * segments, 1 + (r + 1) * segments
        faces += [(lo + k, lo + (k + 1) % segments, hi + (k + 1) % segments, hi + k) for k in range(segments)]
    last = 1 + (n - 1) * segments
    faces += [(last + k, last + (k + 1) % segments, top) for k in range(segments)]
    return np.array(verts), faces


class _Figure:
    """The rest pose of an armature as the mannequin needs it (armature space)."""

    def __init__(self, ob):
        rig = rig_from_armature(ob, single_root=False)
        self.skeleton = rig.skeleton
        self.names = list(rig.skeleton.names)
        self.rest = rig.skeleton.rest_positions()
        self.tails = np.array([ob.data.bones[n].tail_local for n in self.names], dtype=float)
        try:
            self.rolemap = roles.detect(self.skeleton)
        except ValueError:
            self.rolemap = None
        self.ok = self.rolemap is not None and not any(
            self.rolemap.joint_of(r) is None for r in ("pelvis", "head", "thigh_l", "thigh_r"))
        if self.ok:
            self.height = anatomy.body_height(self.skeleton, self.rolemap)
            self.forward, self.left, self.up = anatomy.rest_axes(self.skeleton, self.rolemap)
        else:
            pts = np.concatenate((self.rest, self.tails))
            self.height = float(np.ptp(pts, axis=0).max()) if len(pts) else 1.0
            self.forward, self.left, self.up = np.array([0., -1, 0]), np.array([1., 0, 0]), np.array([0., 0, 1])

    def joint(self, role):
        """Joint index of ``role`` (None when the rig has no bone for it)."""
        if not self.ok:
            return None
        return self.rolemap.index(role, self.skeleton)

    def path(self, first: int, last: int) -> list:
        """Joints from ``first`` down to ``last`` (inclusive); [] if ``last`` is not below it."""
        chain = list(self.skeleton.chain(last))
        return chain[chain.index(first):] if first in chain else []


def _along(fig, joints, radii0, radii1, side, cap=None) -> list:
    """Parts ``[(bone, material, verts, faces)]`` for every bone on the joint path
    ``joints`` (each from its joint to the next), radii interpolated along the path."""
    pts = fig.rest[joints]
    seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    total = max(float(seg.sum()), 1e-9)
    at = np.concatenate(([0.0], np.cumsum(seg) / total))
    r0, r1 = np.asarray(radii0, float), np.asarray(radii1, float)
    parts = []
    for i in range(len(joints) - 1):
        if seg[i] < 1e-6:
            continue
        ra, rb = r0 + (r1 - r0) * at[i], r0 + (r1 - r0) * at[i + 1]
        v, f = capsule(pts[i], pts[i + 1], tuple(ra), tuple(rb), side, cap)
        parts.append((joints[i], "body", v, f))
    return parts


def _torso_parts(fig) -> list:
    """Pelvis, spine to the neck (abdomen widening to the chest), neck and head."""
    H, parts = fig.height, []
    pelvis, neck, head = fig.joint("pelvis"), fig.joint("neck"), fig.joint("head")
    spine = [j for j in (fig.joint(r) for r in ("spine_lower", "spine_mid", "chest")) if j is not None]
    hips = 0.5 * (fig.rest[fig.joint("thigh_l")] + fig.rest[fig.joint("thigh_r")])
    top = fig.rest[spine[0]] if spine else fig.rest[pelvis] + 0.1 * H * fig.up
    half = 0.5 * float(np.linalg.norm(fig.rest[fig.joint("thigh_l")] - fig.rest[fig.joint("thigh_r")]))
    pr = (max(PELVIS_R[0] * H, half + 0.035 * H), PELVIS_R[1] * H)
    v, f = capsule(hips - 0.03 * H * fig.up, top, pr, pr, fig.left, TORSO_CAP * H)
    parts.append((pelvis, "body", v, f))
    end = neck if neck is not None else head
    if spine:
        path = fig.path(spine[0], end)
        parts += _along(fig, path, np.multiply(ABDOMEN_R, H), np.multiply(CHEST_R, H), fig.left, TORSO_CAP * H)
    if neck is not None:
        parts += _along(fig, fig.path(neck, head), (NECK_R * H,) * 2, (NECK_R * H,) * 2, fig.left)
    r = anatomy.head_radius(fig.skeleton, head, fig.rolemap)
    centre = fig.rest[head] + r * fig.up
    v, f = capsule(centre, centre, (HEAD_SIDE * r, r), (HEAD_SIDE * r, r), fig.left, HEAD_UP * r, up=fig.up)
    parts.append((head, "head", v, f))
    nose = centre + 0.92 * r * fig.forward - 0.15 * r * fig.up
    v, f = capsule(nose, nose + 0.22 * r * fig.forward, (0.16 * r, 0.2 * r), (0.1 * r, 0.12 * r), fig.left)
    parts.append((head, "head", v, f))      # a nose: which way the face looks
    return parts


def _limb_parts(fig, side: str) -> list:
    """Arm and leg capsules, the hand and the foot with its toes, of one side ("l"/"r")."""
    H, parts = fig.height, []
    for first, last, r0, r1 in LIMBS:
        a, b = fig.joint(f"{first}_{side}"), fig.joint(f"{last}_{side}")
        if a is not None and b is not None:
            parts += _along(fig, fig.path(a, b), (r0 * H,) * 2, (r1 * H,) * 2, fig.up)
    hand, forearm = fig.joint(f"hand_{side}"), fig.joint(f"forearm_{side}")
    if hand is not None:
        direction = fig.tails[hand] - fig.rest[hand]
        if np.linalg.norm(direction) < 0.02 * H and forearm is not None:
            direction = fig.rest[hand] - fig.rest[forearm]
        d = unit(direction)
        thick = fig.up - (fig.up @ d) * d
        width = np.cross(d, thick) if np.linalg.norm(thick) > 1e-6 else fig.forward
        tip = fig.rest[hand] + HAND_LENGTH * H * d
        v, f = capsule(fig.rest[hand] + 0.01 * H * d, tip, (HAND_WIDTH * H, HAND_THICK * H),
                       (0.8 * HAND_WIDTH * H, 0.8 * HAND_THICK * H), width, 0.012 * H)
        parts.append((hand, "hand", v, f))
    parts += _foot_parts(fig, side)
    return parts


def _foot_parts(fig, side: str) -> list:
    """The foot from behind the ankle to the toe joint, and the toes past it."""
    H, parts = fig.height, []
    foot, toe = fig.joint(f"foot_{side}"), fig.joint(f"toe_{side}")
    if foot is None:
        return parts
    ankle = fig.rest[foot]
    ball = fig.rest[toe] if toe is not None else fig.tails[foot]
    drop = max(float((ankle - ball) @ fig.up), 0.0)
    ahead = (ball - ankle) - ((ball - ankle) @ fig.up) * fig.up
    ahead = unit(ahead) if np.linalg.norm(ahead) > 1e-6 else fig.forward
    heel = ankle - 0.6 * drop * fig.up - 0.035 * H * ahead
    sole = ball + 0.2 * drop * fig.up
    v, f = capsule(heel, sole, (FOOT_WIDTH * H, FOOT_HEIGHT * H), (FOOT_WIDTH * H, 0.7 * FOOT_HEIGHT * H),
                   fig.left, 0.015 * H)
    parts.append((foot, "body", v, f))
    if toe is not None:
        tip = sole + TOE_LENGTH * H * ahead
        v, f = capsule(sole, tip, (0.9 * FOOT_WIDTH * H, TOE_HEIGHT * H), (0.8 * FOOT_WIDTH * H, TOE_HEIGHT * H),
                       fig.left, 0.01 * H)
        parts.append((toe, "body", v, f))
    return parts


def _bone_parts(fig) -> list:
    """A capsule along every bone, for a rig whose body roles are unknown."""
    lengths = np.linalg.norm(fig.tails - fig.rest, axis=1)
    avg = float(np.median(lengths[lengths > 1e-6])) if np.any(lengths > 1e-6) else 0.1
    parts = []
    for j, length in enumerate(lengths):
        if length < 0.2 * avg:
            continue
        r = 0.12 * avg + 0.07 * float(length)
        v, f = capsule(fig.rest[j], fig.tails[j], (r, r), (0.8 * r, 0.8 * r), fig.up)
        parts.append((j, "body", v, f))
    return parts


def body_parts(ob) -> list:
    """The mannequin of armature object ``ob`` as parts ``[(bone name, material, verts
    (N, 3) in armature space, faces)]`` (see the module docstring); reads the rest
    pose only, changes nothing."""
    fig = _Figure(ob)
    if fig.ok:
        parts = _torso_parts(fig) + _limb_parts(fig, "l") + _limb_parts(fig, "r")
    else:
        parts = _bone_parts(fig)
    return [(fig.names[j], mat, v, f) for j, mat, v, f in parts]


# ------------------------------------------------------------------------------------
# The Blender objects
# ------------------------------------------------------------------------------------

def find(ob):
    """The mannequin PainAnim made for armature object ``ob``, or None."""
    for o in bpy.data.objects:
        if o.get(TAG) is not None and o.type == "MESH" and o.parent == ob:
            return o
    return None


def _material(name: str, colour) -> bpy.types.Material:
    mat = bpy.data.materials.new(name)
    mat.diffuse_color = colour
    mat.roughness = 0.6
    mat[TAG] = name
    return mat


def build(context, ob, *, collection=None):
    """Make the mannequin of armature object ``ob`` (replacing one PainAnim made before)
    and return it: one mesh object, parented to ``ob``, a vertex group per bone it uses,
    an Armature modifier, three materials (body, head, hands).  Linked to ``collection``
    (default: the collection ``ob`` is in, else the scene's).  ValueError for an
    armature without bones.  Changes nothing of ``ob``."""
    if not ob.data.bones:
        raise ValueError(f"armature {ob.name!r} has no bones")
    remove(ob)
    parts = body_parts(ob)
    verts, faces, groups, mats, base = [], [], [], [], 0
    for bone, mat, v, f in parts:
        verts.append(v)
        faces += [tuple(base + i for i in face) for face in f]
        groups.append((bone, base, base + len(v)))
        mats += [MATERIALS.index(mat)] * len(f)
        base += len(v)
    name = f"{ob.name} Mannequin"
    me = bpy.data.meshes.new(name)
    me.from_pydata([tuple(p) for p in np.concatenate(verts)], [], faces)
    for key in MATERIALS:
        me.materials.append(_material(f"{name} {key}", COLOURS[key]))
    me.polygons.foreach_set("material_index", np.array(mats, dtype=np.int32))
    me.polygons.foreach_set("use_smooth", np.ones(len(faces), dtype=bool))
    me.update()
    body = bpy.data.objects.new(name, me)
    body[TAG] = ob.name
    body.color = COLOURS["body"]
    coll = collection or (ob.users_collection[0] if ob.users_collection else context.scene.collection)
    coll.objects.link(body)
    body.parent = ob
    body.matrix_parent_inverse.identity()
    for bone, lo, hi in groups:
        vg = body.vertex_groups.get(bone) or body.vertex_groups.new(name=bone)
        vg.add(list(range(lo, hi)), 1.0, "REPLACE")
    mod = body.modifiers.new("Armature", "ARMATURE")
    mod.object = ob
    return body


def remove(ob) -> bool:
    """Delete the mannequin PainAnim made for ``ob`` (its mesh and materials too, when
    nothing else uses them); True if there was one."""
    body = find(ob)
    if body is None:
        return False
    me = body.data
    mats = [m for m in me.materials if m is not None and m.get(TAG)]
    bpy.data.objects.remove(body)
    if me.users == 0:
        bpy.data.meshes.remove(me)
    for m in mats:
        if m.users == 0:
            bpy.data.materials.remove(m)
    return True


def _armature(context):
    ob = context.active_object
    if ob is not None and ob.type == "MESH" and ob.get(TAG) and ob.parent is not None:
        ob = ob.parent                   # the mannequin itself is selected
    return ob if ob is not None and ob.type == "ARMATURE" else None


class PAINANIM_OT_add_mannequin(bpy.types.Operator):
    """Give the active armature a simple body (capsules on its bones) that follows its pose and renders"""

    bl_idname = "painanim.add_mannequin"
    bl_label = "Add Mannequin"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if _armature(context) is None:
            cls.poll_message_set("Select an armature (the active object must be an armature)")
            return False
        return context.mode in ("OBJECT", "POSE")

    def execute(self, context):
        ob = _armature(context)
        try:
            body = build(context, ob)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        self.report({"INFO"}, f"Added {body.name}: {len(body.vertex_groups)} bones, "
                              f"{len(body.data.polygons)} faces")
        return {"FINISHED"}


class PAINANIM_OT_remove_mannequin(bpy.types.Operator):
    """Delete the mannequin PainAnim added to the active armature"""

    bl_idname = "painanim.remove_mannequin"
    bl_label = "Remove Mannequin"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        ob = _armature(context)
        if ob is None or find(ob) is None:
            cls.poll_message_set("The active armature has no mannequin")
            return False
        return context.mode in ("OBJECT", "POSE")

    def execute(self, context):
        ob = _armature(context)
        remove(ob)
        self.report({"INFO"}, f"Removed the mannequin of {ob.name}")
        return {"FINISHED"}


def _menu(self, context):
    self.layout.operator(PAINANIM_OT_add_mannequin.bl_idname, icon="OUTLINER_OB_ARMATURE")


classes = (PAINANIM_OT_add_mannequin, PAINANIM_OT_remove_mannequin)


def register():
    for c in classes:
        bpy.utils.register_class(c)
    bpy.types.VIEW3D_MT_add.append(_menu)


def unregister():
    bpy.types.VIEW3D_MT_add.remove(_menu)
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
