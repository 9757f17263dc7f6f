"""Retargeting: play a clip recorded on one skeleton on another, matched by bone roles.

The paper blends a walk into a hit-and-recovery clip and back (§6, §9), so both clips
must drive one armature; real clips never share a skeleton (names, proportions, rest
poses, units, frame rates all differ).  :func:`retarget` moves a Motion onto a target
Skeleton:

* bones are paired by role (:mod:`painanim.roles`); joints with no role on either side
  but the same name (fingers of two Mixamo rigs) are paired too;
* every paired bone copies the source bone's world-space rotation *relative to its
  rest*, with a rest correction ``C`` so that differing rest poses come out right
  (T-pose vs A-pose, arms hanging, Bandai's rest lying along +X, bone rolls):
  ``G'_t(f) = G_s(f) * C``, ``C = F_s F_t^T``, where ``F`` is the bone's frame in its
  own rest coordinates, built from the bone direction (joint to the next paired joint,
  or the End Site at the ends) and a twist reference (the body's lateral or forward
  axis).  So the target bone's direction follows the source bone's direction on every
  frame, and the pelvis and chest, whose frames are built from two directions (up the
  spine, across the hips or shoulders), face where the source faces;
* target joints between two paired spine joints share the rotation between them
  (slerp by rest length along the chain), so a three-bone spine can follow a five-bone
  one; every other unpaired target joint keeps its rest rotation (identity, or
  ``target_rest``);
* the root moves with the source: the target's hip centre (midpoint of the thigh
  joints; a point every rig has in the same place, unlike its pelvis joint) follows the
  source's, scaled by the ratio of leg lengths (:func:`leg_length`), then is lifted or
  lowered so the target's lowest foot point is where the source's is, scaled, on every
  frame (``ground="frame"``, smoothed over 50 ms; ``"clip"`` uses one constant, the
  median).  Feet of different shape (ankle height, toe length) and legs of different
  proportions would otherwise float or sink by a few centimetres.  The root-motion
  joint (the nearest joint at or above the target pelvis with position channels)
  carries the translation;
* axes and units: the source is first turned into the target's up axis with the same
  axis mapping as Blender's BVH importer (``space.axis_conversion``: file -Z forward /
  Y up to Blender Y forward / Z up, and back).  No unit factor is applied on top of the
  leg ratio: the target skeleton's own size defines its unit, and ``target_unit`` only
  labels the result.  A Skeleton carries no up axis or unit, so ``target_up`` and
  ``target_unit`` default to the target's own when it is a Motion, else to the
  source's.

Rest poses where the skeleton's all-identity pose is not a standing pose (Bandai
Namco: every bone lies along its local X, the right side's frames mirrored) still give
exact bone directions, and the pelvis and chest frames (built from joints hanging off
them) stay right, but limb twist cannot be read from them; for such a source
(:func:`rest_is_upright` is False) the twist reference is the body axis seen from the
bone, averaged over the clip; for such a target pass ``target_rest`` (the local
rotations of its real rest pose), otherwise a warning is added and the twist is
guessed from the tangled rest.

Nothing here mutates its inputs.
"""

from __future__ import annotations

import numpy as np

from . import quat, space
from .motion import Motion, Skeleton, forward_kinematics
from .resample import resample
from .roles import ROLE_PARENT, ROLES, RoleMap, detect, normalize_name

GROUND_SMOOTHING_S = 0.05
"""Standard deviation, in seconds, of the Gaussian that smooths the per-frame foot lift."""

_SPINE = ("pelvis", "spine_lower", "spine_mid", "chest", "neck", "head")
_CHAINS = {
    "spine_lower": ("spine_mid", "chest", "neck", "head"),
    "spine_mid": ("chest", "neck", "head"),
    "neck": ("head",),
    "head": (),
}
for _s in "lr":
    _CHAINS[f"clavicle_{_s}"] = (f"upper_arm_{_s}", f"forearm_{_s}", f"hand_{_s}")
    _CHAINS[f"upper_arm_{_s}"] = (f"forearm_{_s}", f"hand_{_s}")
    _CHAINS[f"forearm_{_s}"] = (f"hand_{_s}",)
    _CHAINS[f"hand_{_s}"] = ()
    _CHAINS[f"thigh_{_s}"] = (f"shin_{_s}", f"foot_{_s}", f"toe_{_s}")
    _CHAINS[f"shin_{_s}"] = (f"foot_{_s}", f"toe_{_s}")
    _CHAINS[f"foot_{_s}"] = (f"toe_{_s}",)
    _CHAINS[f"toe_{_s}"] = ()


def _kind(role: str) -> str:
    return role[:-2] if role[-2:] in ("_l", "_r") else role


# The body axis that fixes a bone's twist: one that is never along the bone in a rest
# pose (the lateral axis for legs and spine, the forward axis for arms, which lie along
# the lateral axis in a T-pose); the second entry is the fallback.
_TWIST_AXIS = {
    "spine_lower": (("pelvis", 0), ("pelvis", 2)), "spine_mid": (("pelvis", 0), ("pelvis", 2)),
    "neck": (("chest", 0), ("chest", 2)), "head": (("chest", 0), ("chest", 2)),
    "clavicle": (("chest", 2), ("chest", 1)), "upper_arm": (("chest", 2), ("chest", 1)),
    "forearm": (("chest", 2), ("chest", 1)), "hand": (("chest", 2), ("chest", 1)),
    "thigh": (("pelvis", 0), ("pelvis", 2)), "shin": (("pelvis", 0), ("pelvis", 2)),
    "foot": (("pelvis", 0), ("pelvis", 1)), "toe": (("pelvis", 0), ("pelvis", 1)),
}


# -- small geometry helpers ---------------------------------------------------------------------------------
def _unit(v, eps=1e-12):
    v = np.asarray(v, dtype=float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, eps)


def _frame(primary, secondary, fallback=None) -> np.ndarray:
    """Rotation matrix with columns (primary, secondary made orthogonal, their cross)."""
    x = _unit(primary)
    for s in (secondary, fallback, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        if s is None:
            continue
        y = np.asarray(s, dtype=float) - x * (x @ s)
        if np.linalg.norm(y) > 0.2 * max(np.linalg.norm(s), 1e-12):
            y = _unit(y)
            return np.stack((x, y, np.cross(x, y)), axis=1)
    raise ValueError("cannot build a frame from parallel directions")


def _path_length(skel: Skeleton, offsets: np.ndarray, top: int, bottom: int) -> float:
    chain = skel.chain(bottom)
    if top not in chain:
        return float(np.linalg.norm(offsets[bottom]))
    below = chain[chain.index(top) + 1:]
    return float(sum(np.linalg.norm(offsets[j]) for j in below))


def _end_vector(skel: Skeleton, j: int) -> np.ndarray:
    e = skel.end_sites[j]
    if np.all(np.isfinite(e)) and np.linalg.norm(e) > 0:
        return e
    return None


def leg_length(skeleton: Skeleton, rolemap: RoleMap = None) -> float:
    """Rest leg length: thigh + shin + foot bone lengths, averaged over both legs.

    Lengths are summed along the joints (twist or connector joints in between count),
    so a rest pose that is not straight (Bandai) measures right.  The foot is the foot
    joint to the toe joint, or the foot's End Site when there is no toe.  ``rolemap``
    defaults to :func:`roles.detect`.  ValueError when neither leg has thigh, shin and
    foot.  Does not mutate its inputs.
    """
    return _leg_length(skeleton, skeleton.offsets, rolemap if rolemap is not None else detect(skeleton))


def _leg_length(skel: Skeleton, offsets: np.ndarray, rm: RoleMap) -> float:
    lengths = []
    for s in "lr":
        th, sh, ft, to = (rm.index(f"{k}_{s}", skel) for k in ("thigh", "shin", "foot", "toe"))
        if th is None or sh is None or ft is None:
            continue
        L = _path_length(skel, offsets, th, sh) + _path_length(skel, offsets, sh, ft)
        if to is not None:
            L += _path_length(skel, offsets, ft, to)
        elif _end_vector(skel, ft) is not None:
            L += float(np.linalg.norm(skel.end_sites[ft]))
        lengths.append(L)
    if not lengths:
        raise ValueError(f"no leg with thigh, shin and foot roles on this skeleton (missing: {rm.missing})")
    return float(np.mean(lengths))


def _rest_world(skel: Skeleton, offsets: np.ndarray, local: np.ndarray = None) -> tuple:
    """World positions (J, 3) and rotations (J, 4) of one pose (identity by default)."""
    J = len(skel)
    rot = quat.identity((1, J)) if local is None else quat.normalize(np.asarray(local, dtype=float)).reshape(1, J, 4)
    p, g = forward_kinematics(skel.parents, offsets.reshape(1, J, 3), rot)
    return p[0], g[0]


# -- body frames ----------------------------------------------------------------------------------------------
def _body_frames(skel: Skeleton, idx: dict, pos: np.ndarray, up_hint: np.ndarray) -> dict:
    """World-space frames (3x3, columns: left, up, forward) of the pelvis and the chest.

    Built from two directions each: across the hips (right thigh joint to left) and up
    the spine for the pelvis; across the shoulders (clavicle or upper arm joints) and up
    to the neck or head for the chest.  These points hang off the pelvis and chest
    themselves, so the frames mean the same on any rest pose.
    """
    def first(names, frm):
        for r in names:
            if r in idx and np.linalg.norm(pos[idx[r]] - pos[frm]) > 1e-9:
                return idx[r]
        return None

    pel = idx["pelvis"]
    if "thigh_l" in idx and "thigh_r" in idx:
        lat_p = pos[idx["thigh_l"]] - pos[idx["thigh_r"]]
    else:
        lat_p = None
    top = first(("spine_lower", "spine_mid", "chest", "neck", "head"), pel)
    up_p = pos[top] - pos[pel] if top is not None else up_hint
    frames = {}
    ch = idx.get("chest")
    lat_c = None
    if ch is not None:
        for a, b in (("clavicle_l", "clavicle_r"), ("upper_arm_l", "upper_arm_r")):
            if a in idx and b in idx and np.linalg.norm(pos[idx[a]] - pos[idx[b]]) > 1e-9:
                lat_c = pos[idx[a]] - pos[idx[b]]
                break
    if lat_p is None:
        lat_p = lat_c if lat_c is not None else np.cross(up_p, np.array([0.0, 0.0, 1.0]))
    frames["pelvis"] = _frame(lat_p, up_p)
    if ch is not None:
        nk = first(("neck", "head"), ch)
        up_c = pos[nk] - pos[ch] if nk is not None else pos[ch] - pos[pel]
        frames["chest"] = _frame(lat_c if lat_c is not None else lat_p, up_c)
    else:
        frames["chest"] = frames["pelvis"]
    return frames


def rest_is_upright(skeleton: Skeleton, rolemap: RoleMap = None) -> bool:
    """Whether the skeleton's all-identity pose is a consistent standing pose.

    True when the legs hang down from the pelvis, the head is up the spine, the
    shoulders run the same way as the hips and no upper arm points up or across the
    body.  False for rests like Bandai Namco's, where every bone lies along its local X
    axis.  Does not mutate its inputs.
    """
    rm = rolemap if rolemap is not None else detect(skeleton)
    idx = rm.indices(skeleton)
    if "pelvis" not in idx:
        return False
    pos, _ = _rest_world(skeleton, skeleton.offsets)
    fr = _body_frames(skeleton, idx, pos, np.array([0.0, 1.0, 0.0]))
    lat, up = fr["pelvis"][:, 0], fr["pelvis"][:, 1]

    def d(a, b):
        return _unit(pos[idx[b]] - pos[idx[a]]) if a in idx and b in idx else None

    for s in "lr":
        for a, b in ((f"thigh_{s}", f"shin_{s}"), (f"shin_{s}", f"foot_{s}")):
            v = d(a, b)
            if v is not None and v @ -up < 0.5:
                return False
        v = d(f"upper_arm_{s}", f"forearm_{s}")
        sign = 1.0 if s == "l" else -1.0
        if v is not None and (v @ up > 0.7 or sign * (v @ lat) < -0.3):
            return False
    v = d("pelvis", "head")
    if v is not None and v @ up < 0.7:
        return False
    if fr["chest"][:, 0] @ lat < 0.7:
        return False
    return True


# -- the retarget ----------------------------------------------------------------------------------------------
def _target_info(target, source: Motion, target_up, target_unit):
    """(skeleton, up axis letter, unit) of a retarget's ``target``, a Skeleton or a Motion.

    A Motion gives its skeleton, up axis and unit; a Skeleton takes the source's. The
    explicit ``target_up`` / ``target_unit`` win. Raises TypeError for anything else.
    """
    if isinstance(target, Motion):
        skel, up, unit = target.skeleton, target.up, target.unit
    elif isinstance(target, Skeleton):
        skel, up, unit = target, source.up, source.unit
    else:
        raise TypeError(f"target must be a Skeleton or a Motion, got {type(target).__name__}")
    return skel, (target_up or up).strip("+").upper(), target_unit or unit


def axis_change(from_up: str, to_up: str) -> np.ndarray:
    """The 3x3 rotation that takes a figure from one up axis to another.

    Y up to Z up is Blender's BVH import mapping (file -Z forward becomes +Y, file Y
    becomes +Z); Z to Y is its inverse; any other pair is the shortest rotation taking
    one axis to the other.
    """
    a, b = from_up.strip("+").upper(), to_up.strip("+").upper()
    if a == b:
        return np.eye(3)
    if (a, b) == ("Y", "Z"):
        return space.axis_conversion("-Z", "Y", "Y", "Z")
    if (a, b) == ("Z", "Y"):
        return space.axis_conversion("Y", "Z", "-Z", "Y")
    u, v = np.zeros(3), np.zeros(3)
    u["XYZ".index(a)] = 1.0
    v["XYZ".index(b)] = 1.0
    return quat.to_matrix(quat.between(u, v))


def _resolve_roles(roles, source_roles, target_roles, sskel, tskel):
    pair = (None, None)
    if roles is not None:
        if not isinstance(roles, (tuple, list)) or len(roles) != 2:
            raise TypeError("roles must be a (source_roles, target_roles) pair")
        pair = tuple(roles)
    if source_roles is not None and pair[0] is not None:
        raise TypeError("source roles given twice (roles and source_roles)")
    if target_roles is not None and pair[1] is not None:
        raise TypeError("target roles given twice (roles and target_roles)")
    sr = source_roles if source_roles is not None else pair[0]
    tr = target_roles if target_roles is not None else pair[1]

    def make(x, skel):
        if x is None:
            return detect(skel)
        if isinstance(x, RoleMap):
            return x
        if isinstance(x, dict):
            return detect(skel, overrides=x)
        raise TypeError("roles must be a RoleMap, a dict of role overrides or None")

    return make(sr, sskel), make(tr, tskel)


def _same_rig(src: Motion, tskel: Skeleton) -> bool:
    """Same names, parents and bone offsets (the joints carrying root motion aside)."""
    s = src.skeleton
    if not s.same_structure(tskel):
        return False
    skip = set(s.chain(src.hips_index()))
    keep = [j for j in range(len(s)) if j not in skip]
    scale = max(float(np.abs(s.offsets).max()), 1e-12)
    return bool(np.allclose(s.offsets[keep], tskel.offsets[keep], rtol=1e-6, atol=1e-7 * scale))


def _effective_offsets(motion: Motion) -> np.ndarray:
    """Rest offsets, with the first frame's translation for joints whose position
    channels replace the OFFSET (Bandai: every joint), except the root-motion joints."""
    s = motion.skeleton
    off = s.offsets.copy()
    skip = set(s.chain(motion.hips_index()))
    for j in range(len(s)):
        if s.position_channels[j] and j not in skip and motion.num_frames:
            off[j] = motion.translations[0, j]
    return off


def _has_tips(skel: Skeleton, idx: dict) -> bool:
    """Whether both legs end in a usable End Site (on the toe, or the foot without toe)."""
    for s in "lr":
        last = idx.get(f"toe_{s}", idx.get(f"foot_{s}"))
        if last is None or _end_vector(skel, last) is None:
            return False
    return True


def _foot_points(skel: Skeleton, idx: dict, pos: np.ndarray, rot: np.ndarray, tips: bool = True) -> np.ndarray:
    """World positions (F, K, 3) of the foot and toe joints of both legs, and with
    ``tips`` the End Site beyond the last of them."""
    pts = []
    for s in "lr":
        last = None
        for k in ("foot", "toe"):
            j = idx.get(f"{k}_{s}")
            if j is not None:
                pts.append(pos[:, j])
                last = j
        if tips and last is not None and _end_vector(skel, last) is not None:
            pts.append(pos[:, last] + quat.rotate(rot[:, last], skel.end_sites[last]))
    if not pts:
        return pos[:, :1]
    return np.stack(pts, axis=1)


def lowest_foot(motion: Motion, rolemap: RoleMap = None, tips: bool = True) -> np.ndarray:
    """Height ``(F,)`` along ``motion.up`` of the lowest foot point on every frame.

    The points are both legs' foot and toe joints and, with ``tips``, the End Site
    beyond the last of them (toe tips).  Pass ``tips=False`` to compare a skeleton whose
    feet end without End Sites.  Does not mutate its inputs.
    """
    rm = rolemap if rolemap is not None else detect(motion.skeleton)
    idx = rm.indices(motion.skeleton)
    pos, rot = motion.forward_kinematics()
    return _foot_points(motion.skeleton, idx, pos, rot, tips)[..., motion.up_index].min(axis=1)


def feet_have_tips(skeleton: Skeleton, rolemap: RoleMap = None) -> bool:
    """Whether both feet of ``skeleton`` end in End Sites (see :func:`lowest_foot`)."""
    rm = rolemap if rolemap is not None else detect(skeleton)
    return _has_tips(skeleton, rm.indices(skeleton))


def _smooth(x: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian low-pass of a (F,) signal, ``sigma`` in frames, ends held."""
    if sigma < 0.5 or len(x) < 2:
        return x
    r = int(np.ceil(3.0 * sigma))
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma) ** 2)
    k /= k.sum()
    return np.convolve(np.pad(x, r, mode="edge"), k, mode="valid")


def _hip_centre(idx: dict, pos: np.ndarray) -> np.ndarray:
    if "thigh_l" in idx and "thigh_r" in idx:
        return 0.5 * (pos[:, idx["thigh_l"]] + pos[:, idx["thigh_r"]])
    return pos[:, idx["pelvis"]]


class _Side:
    """One side of a retarget: skeleton, roles, reference pose and body frames.

    ``pos``/``W`` are the world positions and rotations of the reference pose (the
    all-identity rest, or the target's ``target_rest``); ``frames`` the pelvis and chest
    frames in that pose.
    """

    def __init__(self, skel: Skeleton, rm: RoleMap, offsets: np.ndarray, local_ref: np.ndarray, up_vec):
        self.skel, self.rm = skel, rm
        self.idx = rm.indices(skel)
        if "pelvis" not in self.idx:
            raise ValueError("no pelvis role")
        self.local_ref = local_ref
        self.pos, self.W = _rest_world(skel, offsets, local_ref)
        self.frames = _body_frames(skel, self.idx, self.pos, up_vec)

    def to_local(self, j: int, v: np.ndarray) -> np.ndarray:
        """A reference-pose world vector in joint ``j``'s own frame."""
        return quat.rotate(quat.conjugate(self.W[j]), v)


def _corrections(s: _Side, t: _Side, s_rot: np.ndarray, s_upright: bool) -> tuple:
    """Rest corrections: ``(C, drive)``, target joint -> quaternion, target joint -> source joint.

    The source side's reference pose is its identity rest, so its world and local
    vectors coincide there.
    """
    paired = [r for r in ROLES if r in s.idx and r in t.idx]
    C, drive = {}, {}

    def s_axis(body, col, j):
        """Source body axis seen from joint j: at rest, or averaged over the clip when
        the rest is not a standing pose (then only the motion says where "left" is)."""
        axis = s.frames[body][:, col]
        if s_upright:
            return axis
        b = s.idx.get(body, s.idx["pelvis"])
        world = quat.rotate(s_rot[:, b], axis)
        return quat.rotate(quat.conjugate(s_rot[:, j]), world).mean(axis=0)

    def t_axis(body, col, j):
        return t.to_local(j, t.frames[body][:, col])

    for role in paired:
        sj, tj = s.idx[role], t.idx[role]
        kind = _kind(role)
        drive[tj] = sj
        if role in ("pelvis", "chest"):
            Fs = s.frames[role]
            Ft = quat.to_matrix(quat.conjugate(t.W[tj])) @ t.frames[role]
            C[tj] = quat.from_matrix(Fs @ Ft.T)
            continue
        ds = dt = None
        nxt = next((r for r in _CHAINS[role] if r in paired), None)
        if nxt is not None:
            vs = s.pos[s.idx[nxt]] - s.pos[sj]
            vt = t.pos[t.idx[nxt]] - t.pos[tj]
            if np.linalg.norm(vs) > 1e-9 and np.linalg.norm(vt) > 1e-9:
                ds, dt = vs, t.to_local(tj, vt)
        if ds is None:
            ds = _tip_vector(s.skel, s.pos, sj, kind)
            dt = _tip_vector(t.skel, t.pos, tj, kind, t.W[tj])
        if ds is None or dt is None:
            # nothing to compare (Bandai's zero End Sites): keep the correction of the
            # role above, carried over to this joint's own reference frame
            up = ROLE_PARENT[role]
            while up is not None and t.idx.get(up) not in C:
                up = ROLE_PARENT[up]
            C[tj] = _carry(C, t.W, t.idx[up], tj) if up is not None else t.W[tj]
            continue
        (b1, c1), (b2, c2) = _TWIST_AXIS[kind]
        Fs = _frame(ds, s_axis(b1, c1, sj), s_axis(b2, c2, sj))
        Ft = _frame(dt, t_axis(b1, c1, tj), t_axis(b2, c2, tj))
        C[tj] = quat.from_matrix(Fs @ Ft.T)
    # joints with no role on either side but the same name (fingers of two Mixamo rigs)
    # follow their namesake with the correction of the nearest driven joint above
    s_unmapped, t_unmapped = set(s.rm.unmapped), set(t.rm.unmapped)
    s_free = {normalize_name(n): j for j, n in enumerate(s.skel.names) if n in s_unmapped}
    for tj, n in enumerate(t.skel.names):
        sj = s_free.get(normalize_name(n))
        if tj in drive or n not in t_unmapped or sj is None:
            continue
        a = int(t.skel.parents[tj])
        while a >= 0 and a not in C:
            a = int(t.skel.parents[a])
        C[tj] = _carry(C, t.W, a, tj) if a >= 0 else t.W[tj]
        drive[tj] = sj
    return C, drive


def _spread(t: _Side, drive: dict) -> dict:
    """Undriven target joints between two driven spine joints: joint -> (a, b, fraction)."""
    spread = {}
    spine = {t.idx[r] for r in _SPINE if r in t.idx and t.idx[r] in drive}
    off = t.skel.offsets
    for b in spine:
        between = []
        for a in reversed(t.skel.chain(b)[:-1]):
            if a in drive:
                if a in spine and between:
                    total = _path_length(t.skel, off, a, b)
                    for k in between:
                        spread[k] = (a, b, _path_length(t.skel, off, a, k) / total if total > 0 else 0.0)
                break
            between.append(a)
    return spread


def _target_rotations(t: _Side, s_rot: np.ndarray, C: dict, drive: dict, spread: dict) -> tuple:
    """World ``(F, J, 4)`` and local rotations of the target on every frame."""
    F, J = s_rot.shape[0], len(t.skel)
    parents = t.skel.parents
    G = np.empty((F, J, 4))
    driven = {j: quat.mul(s_rot[:, drive[j]], C[j]) for j in drive}
    for j in range(J):
        p = int(parents[j])
        if j in driven:
            G[:, j] = driven[j]
        elif j in spread:
            # share the change from the reference pose between a and b
            a, b, f = spread[j]
            qa = quat.mul(G[:, a], quat.conjugate(t.W[a]))
            qb = quat.mul(driven[b], quat.conjugate(t.W[b]))
            G[:, j] = quat.mul(quat.slerp(qa, qb, f), t.W[j])
        elif p < 0:
            G[:, j] = t.local_ref[j]
        else:
            G[:, j] = quat.mul(G[:, p], t.local_ref[j])
    local = np.empty_like(G)
    root = parents < 0
    local[:, root] = G[:, root]
    rest = np.nonzero(~root)[0]
    local[:, rest] = quat.mul(quat.conjugate(G[:, parents[rest]]), G[:, rest])
    return G, quat.normalize(local)


def _root_translations(s: _Side, t: _Side, src: Motion, s_pos, s_rot, trans, G, local, ratio, u, ground):
    """``trans`` with the root-motion joint moved so the hip centre follows the source."""
    tskel = t.skel
    pel = t.idx["pelvis"]
    r0 = next((j for j in reversed(tskel.chain(pel)) if tskel.position_channels[j]), pel)
    t_pos, t_rot = forward_kinematics(tskel.parents, trans, local)
    delta = ratio * _hip_centre(s.idx, s_pos) - _hip_centre(t.idx, t_pos)
    tips = _has_tips(s.skel, s.idx) and _has_tips(tskel, t.idx)
    s_low = _foot_points(s.skel, s.idx, s_pos, s_rot, tips)[..., u].min(axis=1)
    t_low = (_foot_points(tskel, t.idx, t_pos, t_rot, tips)[..., u] + delta[:, None, u]).min(axis=1)
    lift = ratio * s_low - t_low
    # The exact per-frame lift jumps where the lowest point passes from one foot to the
    # other at slightly different times on the two skeletons (toe-off with feet of
    # different length); a 50 ms Gaussian keeps the pelvis smooth and the feet within
    # a centimetre or two of the exact match.
    delta[:, u] += _smooth(lift, GROUND_SMOOTHING_S * src.fps) if ground == "frame" else float(np.median(lift))
    p0 = int(tskel.parents[r0])
    if p0 >= 0:
        delta = quat.rotate(quat.conjugate(G[:, p0]), delta)
    out = trans.copy()
    out[:, r0] += delta
    return out


UNMATCHED_PREFIX = "retarget: target joints with no source joint keep their rest pose: "


def retarget(source: Motion, target, roles=None, *, source_roles=None, target_roles=None, fps=None,
             target_up=None, target_unit=None, target_rest=None, ground="frame") -> Motion:
    """``source`` played on the ``target`` skeleton: a new Motion on (a copy of) it.

    target        a Skeleton, or a Motion whose skeleton, up axis and unit are used
    roles         optional ``(source_roles, target_roles)`` pair; each a RoleMap, a dict
                  of role overrides for :func:`roles.detect`, or None to detect
    source_roles, target_roles  the same, one side at a time
    fps           resample the source to this rate first (``resample.resample``)
    target_up     "X", "Y" or "Z"; default the target Motion's, else the source's
    target_unit   the result's unit label; default the target Motion's, else the source's
    target_rest   optional ``(J, 4)`` local rotations of the target's real rest pose
                  when its all-identity pose is not one (bone-local frames with rolls,
                  Bandai-style rests); unpaired joints then keep these rotations
    ground        "frame" (default): on every frame the root is lifted or lowered so the
                  target's lowest foot point is where the source's is, scaled by the leg
                  ratio, the lift smoothed over ``GROUND_SMOOTHING_S``; "clip": one
                  constant for the whole clip (the median of those lifts), keeping the
                  source's hip height curve exactly scaled

    See the module docstring for the method.  Retargeting a clip onto its own skeleton
    returns it unchanged.  Raises ValueError when a side has no pelvis or no leg.  Does
    not mutate its inputs.
    """
    if ground not in ("frame", "clip"):
        raise ValueError(f"ground must be 'frame' or 'clip', got {ground!r}")
    tskel, t_up, t_unit = _target_info(target, source, target_up, target_unit)
    src = resample(source, fps) if fps is not None else source
    if src.up.strip("+").upper() != t_up:
        src = space.transform(src, axis_change(src.up, t_up), 1.0, up=t_up, unit=src.unit)
    sskel, Jt = src.skeleton, len(tskel)
    srm, trm = _resolve_roles(roles, source_roles, target_roles, sskel, tskel)
    u = "XYZ".index(t_up)
    up_vec = np.eye(3)[u]
    local_ref = quat.identity((Jt,)) if target_rest is None else quat.normalize(np.asarray(target_rest, dtype=float))
    if local_ref.shape != (Jt, 4):
        raise ValueError(f"target_rest must be ({Jt}, 4) local rotations")
    s_off = _effective_offsets(src)
    sides = []
    for name, skel, rm, off, ref in (("source", sskel, srm, s_off, quat.identity((len(sskel),))),
                                     ("target", tskel, trm, tskel.offsets, local_ref)):
        try:
            sides.append(_Side(skel, rm, off, ref, up_vec))
        except ValueError:
            raise ValueError(f"the {name} skeleton has no pelvis role; give it in the {name} role overrides") from None
    s, t = sides
    warnings = list(src.warnings)
    s_pos, s_rot = forward_kinematics(sskel.parents, src.translations, src.rotations)

    same = target_rest is None and _same_rig(src, tskel)
    if same:
        # one rig: the rests agree by definition, rotations copy over unchanged
        C, drive = {j: quat.identity() for j in range(Jt)}, {j: j for j in range(Jt)}
    else:
        if target_rest is None and not rest_is_upright(tskel, trm):
            warnings.append("retarget: the target's rest pose is not upright; bone twist is guessed "
                            "(pass target_rest with its real rest rotations)")
        C, drive = _corrections(s, t, s_rot, rest_is_upright(sskel, srm))
    spread = _spread(t, drive)
    G, local = _target_rotations(t, s_rot, C, drive, spread)
    unmatched = [n for j, n in enumerate(tskel.names) if j not in drive and j not in spread]
    if unmatched:
        warnings.append(UNMATCHED_PREFIX + ", ".join(unmatched))

    trans = src.translations.copy() if same else np.broadcast_to(tskel.offsets, (src.num_frames, Jt, 3)).copy()
    s_leg, t_leg = _leg_length(sskel, s_off, srm), _leg_length(tskel, tskel.offsets, trm)
    if not (0 < s_leg < np.inf and 0 < t_leg < np.inf and 0 < t_leg / s_leg < np.inf):
        raise ValueError(f"cannot scale the clip onto the target: leg lengths {s_leg:.4g} (source) "
                         f"and {t_leg:.4g} (target) must be positive and finite")
    ratio = t_leg / s_leg
    trans = _root_translations(s, t, src, s_pos, s_rot, trans, G, local, ratio, u, ground)
    fwd = space.axis_name(t.frames["pelvis"][:, 2])
    return Motion(skeleton=tskel.copy(), translations=trans, rotations=local, fps=src.fps, up=t_up,
                  unit=t_unit, forward=fwd, name=src.name, warnings=warnings)


def _carry(C: dict, t_W: np.ndarray, a: int, j: int) -> np.ndarray:
    """Joint ``a``'s rest correction for joint ``j``: the same rotation from the source
    bone, expressed in ``j``'s reference frame (``C_a W_a^-1 W_j``)."""
    return quat.mul(quat.mul(C[a], quat.conjugate(t_W[a])), t_W[j])


def _tip_vector(skel: Skeleton, pos: np.ndarray, j: int, kind: str, w=None):
    """Local direction of an end bone: its End Site, else (not for the head, whose
    children are face bones) the centre of its descendants; None if neither exists."""
    e = _end_vector(skel, j)
    if e is not None:
        return e
    if kind == "head":
        return None
    desc = skel.descendants(j)[1:]
    if not desc:
        return None
    v = pos[desc].mean(axis=0) - pos[j]
    if np.linalg.norm(v) < 1e-9:
        return None
    return v if w is None else quat.rotate(quat.conjugate(w), v)
