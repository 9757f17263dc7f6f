"""Aligned blends and partial blends between two motions (paper §6.1-§6.3).

A blend goes from motion A at frame ``a`` to motion B at frame ``b`` over ``t_b``
frames (``docs/design.md`` §2, §3):

* **Alignment (§6.1).**  B is moved rigidly so that its root-motion joint at ``b``
  lands on A's at ``a``.  ``"ground"`` (default, Kovar et al. 2002) translates in the
  ground plane only and turns B about the vertical axis so that its heading at ``b``
  equals A's at ``a``; ``"xyz"`` is the paper's literal rule (full 3D translation, no
  turn); ``"none"`` leaves B where it is.  The rigid transform (a turn about a pivot
  at the root-motion joint's world position, then a translation) is applied to the
  local transform of the joint that carries the root motion: the skeleton root when
  it moves (CMU, assimp), the ``Hips`` under Bandai Namco's still ``joint_Root``
  (:func:`transform_root` says why).
* **Interpolation (§6.2).**  Per frame a ratio ``r_f`` from :mod:`painanim.curves`;
  local translations are lerped and local rotations slerped on the shorter arc, so bone
  lengths stay the rest lengths.  The root-motion joint is blended in world space (its
  world position lerped, its world rotation slerped, then expressed in the blended
  parent's frame): lerping a Bandai ``Hips`` translation under a slerped, turned
  ``joint_Root`` would swing the body around the world origin mid-blend.
* **Partial blending (§6.3).**  ``r_fj = p_fj * r_f`` per joint and frame; the root
  translation (and every joint on the chain from the skeleton root down to the
  root-motion joint) uses the root-motion joint's weight.

The heading ``"ground"`` aligns on is :func:`painanim.anatomy.heading` (from the thighs,
whatever the rest pose); :func:`facing`, :func:`heading`, :func:`hip_joints` and
:func:`role_index` are that module's, imported here.

No function here mutates its inputs; every Motion returned owns new arrays.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import curves, quat
from .anatomy import detect_roles as _detect_roles  # noqa: F401  (pipeline reads it as blend._detect_roles)
from .anatomy import (
    facing,  # noqa: F401  (callers of blend.facing)
    heading,
    hip_joints,
    role_index,
)
from .motion import Motion, concat

ALIGN_MODES = ("ground", "xyz", "none")


# -- turns about the up axis ------------------------------------------------------------------

def yaw(motion: Motion, angle) -> np.ndarray:
    """Quaternions ``(..., 4)`` turning by ``angle`` radians about ``+motion.up``."""
    angle = np.asarray(angle, dtype=float)
    return quat.from_axis_angle(np.broadcast_to(motion.up_vector, angle.shape + (3,)), angle)


def _wrap(angle):
    return (np.asarray(angle, dtype=float) + np.pi) % (2.0 * np.pi) - np.pi


# -- alignment (§6.1) --------------------------------------------------------------------------

@dataclass(frozen=True)
class Alignment:
    """A rigid move of a whole motion: ``p -> R (p - pivot) + pivot + offset``.

    ``rotation`` is the quaternion of ``R`` (a turn about the up axis, or identity).
    """

    rotation: np.ndarray
    pivot: np.ndarray
    offset: np.ndarray

    def apply_points(self, p) -> np.ndarray:
        """World points ``(..., 3)`` moved by this alignment (new array)."""
        p = np.asarray(p, dtype=float)
        return quat.rotate(self.rotation, p - self.pivot) + self.pivot + self.offset

    def apply_rotations(self, q) -> np.ndarray:
        """World rotations ``(..., 4)`` turned by this alignment (new array)."""
        return quat.normalize(quat.mul(self.rotation, q))

    @property
    def angle(self) -> float:
        """Turn angle in radians (0 for a pure translation)."""
        return float(quat.angle(self.rotation))


def _check_frame(motion: Motion, frame, what: str) -> int:
    if isinstance(frame, bool) or not float(frame).is_integer():
        raise ValueError(f"{what} must be a whole frame index, got {frame!r}")
    frame = int(frame)
    if not 0 <= frame < motion.num_frames:
        raise ValueError(f"{what} = {frame} is outside {motion.name or 'the motion'!s} "
                         f"(frames 0 .. {motion.num_frames - 1})")
    return frame


def _check_mode(mode: str) -> str:
    if mode not in ALIGN_MODES:
        raise ValueError(f"unknown alignment {mode!r}; expected one of {', '.join(ALIGN_MODES)}")
    return mode


def alignment(b_motion: Motion, frame_b: int, a_motion: Motion, frame_a: int, mode: str = "ground",
              hips=None, rolemap=None, heading_window: int = 0) -> Alignment:
    """The rigid move that aligns B at ``frame_b`` onto A at ``frame_a`` (§6.1).

    The pivot is B's root-motion joint (``hips_index``) at ``frame_b``.  Modes: see the
    module docstring.  ``hips`` (left, right thigh indices) and ``heading_window`` feed
    :func:`heading` for ``"ground"``.  Does not mutate its inputs.
    """
    _check_mode(mode)
    frame_b = _check_frame(b_motion, frame_b, "frame_b")
    frame_a = _check_frame(a_motion, frame_a, "frame_a")
    if mode == "ground" and hips is None and rolemap is None \
            and a_motion.skeleton.same_structure(b_motion.skeleton):
        hips = hip_joints(a_motion.skeleton)  # one role detection for both clips
    if b_motion.up != a_motion.up:
        raise ValueError(f"motions have different up axes ({a_motion.up} and {b_motion.up}); convert one first")
    # Only the frames around the alignment frames matter: FK on that window alone.
    sb, kb = _window(b_motion, frame_b, heading_window)
    wb = sb.forward_kinematics()
    pivot = wb[0][kb, b_motion.hips_index()].copy()
    ident = quat.identity()
    if mode == "none":
        return Alignment(ident, pivot, np.zeros(3))
    sa, ka = _window(a_motion, frame_a, heading_window)
    wa = sa.forward_kinematics()
    target = wa[0][ka, a_motion.hips_index()]
    offset = target - pivot
    if mode == "xyz":
        return Alignment(ident, pivot, offset)
    up = a_motion.up_vector
    offset = offset - (offset @ up) * up
    ha = heading(sa, hips, rolemap, wa, heading_window)[ka]
    hb = heading(sb, hips, rolemap, wb, heading_window)[kb]
    return Alignment(yaw(a_motion, _wrap(ha - hb)), pivot, offset)


def _window(motion: Motion, frame: int, half: int) -> tuple:
    """``(frames frame-half .. frame+half of motion, index of frame in them)``."""
    lo = max(0, frame - int(half))
    hi = min(motion.num_frames, frame + int(half) + 1)
    return motion.frames(lo, hi), frame - lo


def _still(values: np.ndarray) -> bool:
    return len(values) < 2 or float(np.ptp(values, axis=0).max()) <= 1e-12


def transform_root(motion: Motion, move: Alignment) -> Motion:
    """``motion`` moved rigidly by ``move``: ``p -> R (p - pivot) + pivot + offset`` (new Motion).

    The move goes into the local transform of the joint carrying the root motion
    (``hips_index``): the skeleton root itself when it moves (CMU, assimp), else, when
    every joint above it is still (Bandai's ``joint_Root`` above ``Hips``), the moving
    joint, expressed in its still parent's frame.  Moving the still ``joint_Root``
    instead would work for one clip, but a blend whose frames come from two alignments
    would then move ``joint_Root`` and ``hips_index`` of the result would point at it.
    Everything below follows, so every joint moves by the same rigid transform.
    """
    t = motion.translations.copy()
    q = motion.rotations.copy()
    sk = motion.skeleton
    h = motion.hips_index()
    above = sk.chain(h)[:-1]
    if h > 0 and all(_still(t[:, j]) and _still(q[:, j]) for j in above):
        pos, rot = _chain_world(above, t, q)
        p_h = pos + quat.rotate(rot, t[:, h])
        g_h = quat.mul(rot, q[:, h])
        inv = quat.conjugate(rot)
        t[:, h] = quat.rotate(inv, move.apply_points(p_h) - pos)
        q[:, h] = quat.normalize(quat.mul(inv, move.apply_rotations(g_h)))
    else:
        t[:, 0] = move.apply_points(t[:, 0])
        q[:, 0] = move.apply_rotations(q[:, 0])
    return motion.replace(skeleton=sk.copy(), translations=t, rotations=q, warnings=list(motion.warnings))


def translate(motion: Motion, offset) -> Motion:
    """``motion`` moved by the world vector ``offset`` (:func:`transform_root` with no
    turn; new Motion)."""
    return transform_root(motion, Alignment(quat.identity(), np.zeros(3), np.asarray(offset, dtype=float)))


def align(b_motion: Motion, frame_b: int, a_motion: Motion, frame_a: int, mode: str = "ground",
          hips=None, rolemap=None, heading_window: int = 0) -> Motion:
    """A copy of B moved so that frame ``frame_b`` lines up with A's ``frame_a`` (§6.1).

    ``"ground"``: B's root-motion joint at ``frame_b`` is over A's at ``frame_a`` (same
    ground-plane position, B keeps its own height) and B's heading there equals A's.
    ``"xyz"``: full translation, no turn.  ``"none"``: an unchanged copy.
    Neither input is mutated.
    """
    move = alignment(b_motion, frame_b, a_motion, frame_a, mode, hips, rolemap, heading_window)
    if mode == "none":
        return b_motion.copy()  # bit for bit, not B turned by an identity
    return transform_root(b_motion, move)


_align = align  # blend() and friends take a parameter called ``align``


# -- posture interpolation (§6.2, §6.3) -----------------------------------------------------------

def _root_motion_joint(*motions) -> int:
    """The joint carrying root motion, asked of every motion: a clip that happens not
    to move (a one-frame take) must not hide that Bandai's motion lives on ``Hips``."""
    for m in motions:
        h = m.hips_index()
        if h > 0:
            return h
    return 0


def _check_pair(a: Motion, b: Motion) -> None:
    if not a.skeleton.same_structure(b.skeleton):
        raise ValueError(f"cannot blend {a.name or 'A'!s} and {b.name or 'B'!s}: the skeletons differ "
                         "(joint names or hierarchy); retarget one onto the other first")
    if a.up != b.up or a.unit != b.unit:
        raise ValueError(f"cannot blend motions in different spaces (up {a.up}/{b.up}, unit {a.unit}/{b.unit})")
    if abs(a.fps - b.fps) > 1e-6 * a.fps:
        raise ValueError(f"cannot blend motions at {a.fps:g} and {b.fps:g} fps; resample one first")
    h = _root_motion_joint(a, b)
    inner = np.ones(len(a.skeleton), dtype=bool)
    inner[a.skeleton.chain(h)] = False
    diff = np.abs(a.skeleton.offsets[inner] - b.skeleton.offsets[inner])
    size = max(a.figure_height(), 1e-12)
    if diff.size and diff.max() > 1e-4 * size:
        j = np.nonzero(inner)[0][int(np.argmax(diff.max(axis=1)))]
        raise ValueError(f"cannot blend {a.name or 'A'!s} and {b.name or 'B'!s}: bone "
                         f"{a.skeleton.names[j]!r} has different rest offsets; retarget first")


def _weights(weights, F: int, J: int) -> np.ndarray:
    w = np.asarray(weights, dtype=float)
    if w.ndim == 0:
        w = np.full((F, J), float(w))
    elif w.ndim == 1:
        if len(w) != F:
            raise ValueError(f"per-frame weights must have one value per frame ({F}), got {len(w)}")
        w = np.repeat(w[:, None], J, axis=1)
    elif w.ndim == 2 and w.shape[1] == J and w.shape[0] in (1, F):
        w = np.broadcast_to(w, (F, J)).copy()
    else:
        raise ValueError(f"weights must be a scalar, (F,) = ({F},) or (F, J) = ({F}, {J}); got {w.shape}")
    if not np.all(np.isfinite(w)) or w.min() < 0.0 or w.max() > 1.0:
        raise ValueError("blend weights must lie in [0, 1]")
    return w


def _chain_world(chain, translations, rotations):
    pos = rot = None
    for j in chain:
        if pos is None:
            pos, rot = translations[:, j], rotations[:, j]
        else:
            pos = pos + quat.rotate(rot, translations[:, j])
            rot = quat.mul(rot, rotations[:, j])
    return pos, rot


def _mix(ta, qa, tb, qb, w, chain):
    """Lerp/slerp ``(F, J, ...)`` arrays with weights ``w (F, J)``; exact at 0 and 1."""
    w = w.copy()
    h = chain[-1]
    w[:, chain] = w[:, h:h + 1]
    wt = w[..., None]
    t = np.where(wt == 0.0, ta, np.where(wt == 1.0, tb, ta + (tb - ta) * wt))
    q = np.where(wt == 0.0, qa, np.where(wt == 1.0, qb, quat.slerp(qa, qb, w)))
    if len(chain) > 1:
        wh = w[:, h]
        part = (wh > 0.0) & (wh < 1.0)
        if np.any(part):
            pa, ga = _chain_world(chain, ta[part], qa[part])
            pb, gb = _chain_world(chain, tb[part], qb[part])
            whp = wh[part]
            p = pa + (pb - pa) * whp[:, None]
            g = quat.slerp(ga, gb, whp)
            pp, gp = _chain_world(chain[:-1], t[part], q[part])
            inv = quat.conjugate(gp)
            t[part, h] = quat.rotate(inv, p - pp)
            q[part, h] = quat.normalize(quat.mul(inv, g))
    return t, q


def blend_postures(a_motion: Motion, b_motion: Motion, weights, root_joint: int = None) -> Motion:
    """Frame-by-frame mix of two equally long motions on one skeleton (new Motion).

    ``weights`` is the weight of B: a scalar, ``(F,)`` per frame (``r_f``) or
    ``(F, J)`` / ``(1, J)`` per frame and joint (``r_fj``); 0 gives A's values exactly,
    1 gives B's exactly.  Translations are lerped, rotations slerped on the shorter arc;
    the root-motion joint ``root_joint`` (default: found from the motions) is blended
    in world space and its ancestors take its weight (module docstring).  The result
    has A's skeleton, fps and labels.  Neither input is mutated.
    """
    _check_pair(a_motion, b_motion)
    F, J = a_motion.num_frames, len(a_motion.skeleton)
    if b_motion.num_frames != F:
        raise ValueError(f"blend_postures needs equally long motions, got {F} and {b_motion.num_frames} frames")
    w = _weights(weights, F, J)
    h = _root_motion_joint(a_motion, b_motion) if root_joint is None else int(root_joint)
    t, q = _mix(a_motion.translations, a_motion.rotations, b_motion.translations, b_motion.rotations,
                w, a_motion.skeleton.chain(h))
    return a_motion.replace(skeleton=a_motion.skeleton.copy(), translations=t, rotations=q,
                            warnings=list(a_motion.warnings))


def _check_blend_args(a, frame_a, b, frame_b, t_b, curve):
    _check_pair(a, b)
    r = curves.ratio(curve, t_b)
    t_b = len(r)
    frame_a = _check_frame(a, frame_a, "frame_a")
    frame_b = _check_frame(b, frame_b, "frame_b")
    if frame_a + t_b > a.num_frames:
        raise ValueError(f"a blend of {t_b} frames from frame_a = {frame_a} runs past the end of "
                         f"{a.name or 'A'!s} ({a.num_frames} frames)")
    if frame_b + t_b > b.num_frames:
        raise ValueError(f"a blend of {t_b} frames from frame_b = {frame_b} runs past the end of "
                         f"{b.name or 'B'!s} ({b.num_frames} frames)")
    return frame_a, frame_b, r


def blend(a: Motion, frame_a: int, b: Motion, frame_b: int, t_b: int, curve: str = "ease_in_out",
          align: str = "ground", hips=None, rolemap=None, heading_window: int = 0) -> Motion:
    """Transition from A at ``frame_a`` to B at ``frame_b`` over ``t_b`` frames (§6).

    Result frames: ``A[0 .. frame_a-1]``; then for ``f = 0 .. t_b-1`` the mix of
    ``A[frame_a+f]`` and aligned ``B[frame_b+f]`` with ``r_f = curves.ratio(curve, t_b)``
    (so result frame ``frame_a`` is ``A[frame_a]`` and ``frame_a+t_b-1`` is aligned
    ``B[frame_b+t_b-1]``); then aligned ``B[frame_b+t_b ..]``.  Result frame ``i >=
    frame_a`` shows B's frame ``i - frame_a + frame_b``.  ``t_b == 1`` is a cut.
    ``align``: "ground" (default), "xyz" or "none" (see :func:`align`); ``hips``,
    ``rolemap`` and ``heading_window`` go to :func:`alignment`.  Raises
    ValueError when a frame or the blend falls outside a clip, or the skeletons, frame
    rates or spaces differ.  Neither input is mutated.
    """
    _check_mode(align)
    frame_a, frame_b, r = _check_blend_args(a, frame_a, b, frame_b, t_b, curve)
    t_b = len(r)
    bb = _align(b, frame_b, a, frame_a, align, hips, rolemap, heading_window)
    h = _root_motion_joint(a, b)
    mid = blend_postures(a.frames(frame_a, frame_a + t_b), bb.frames(frame_b, frame_b + t_b), r, root_joint=h)
    return concat([a.frames(0, frame_a), mid, bb.frames(frame_b + t_b)], a, name=f"{a.name}>{b.name}")


def _joint_weights(p, rows: int, t_b: int, J: int) -> np.ndarray:
    """Per-joint weights ``p`` as one row per overlap frame ``(rows, J)``."""
    p = np.asarray(p, dtype=float)
    if p.ndim == 1 and len(p) == J:
        out = np.broadcast_to(p, (rows, J))
    elif p.ndim == 2 and p.shape[1] == J and p.shape[0] == rows:
        out = p
    elif p.ndim == 2 and p.shape[1] == J and p.shape[0] == t_b:
        # Over the transition only; its last row holds afterwards.
        out = np.concatenate((p, np.broadcast_to(p[-1], (rows - t_b, J))), axis=0)
    else:
        raise ValueError(f"p must be (J,) = ({J},), (t_b, J) = ({t_b}, {J}) or (N, J) = ({rows}, {J}) "
                         f"with N the overlap of the two clips; got {p.shape}")
    if not np.all(np.isfinite(out)) or out.min() < 0.0 or out.max() > 1.0:
        raise ValueError("partial blend weights p must lie in [0, 1]")
    return np.array(out, dtype=float)


def partial_blend(a: Motion, frame_a: int, b: Motion, frame_b: int, t_b: int, p, curve: str = "ease_in_out",
                  align: str = "ground", hips=None, rolemap=None, heading_window: int = 0) -> Motion:
    """A blend in which joint ``j`` moves to B only by ``p_fj`` (§6.3): ``r_fj = p_fj r_f``.

    ``p``: ``(J,)`` per joint, or per frame and joint, either ``(t_b, J)`` over the
    transition (its last row then holds) or ``(N, J)`` with one row per frame of the
    overlap, ``N = min(len(A) - frame_a, len(B) - frame_b)``.  Frames as in
    :func:`blend`, except that joints whose final weight is below 1 keep mixing
    ``A[frame_a+f]`` with aligned ``B[frame_b+f]`` after the transition, so the result
    then ends with the shorter clip.  Where the weights end at 1 on every joint the
    result equals :func:`blend`.  The root translation uses the root-motion joint's
    weight.  Neither input is mutated.
    """
    _check_mode(align)
    frame_a, frame_b, r = _check_blend_args(a, frame_a, b, frame_b, t_b, curve)
    t_b = len(r)
    J = len(a.skeleton)
    n = min(a.num_frames - frame_a, b.num_frames - frame_b)
    w = _joint_weights(p, n, t_b, J)
    w[:t_b] *= r[:, None]
    k = n if np.any(w[t_b:] < 1.0) else t_b
    bb = _align(b, frame_b, a, frame_a, align, hips, rolemap, heading_window)
    h = _root_motion_joint(a, b)
    mid = blend_postures(a.frames(frame_a, frame_a + k), bb.frames(frame_b, frame_b + k), w[:k], root_joint=h)
    tail = bb.frames(frame_b + k) if k == t_b else bb.frames(0, 0)
    return concat([a.frames(0, frame_a), mid, tail], a, name=f"{a.name}>{b.name}")


def overlay(a: Motion, b: Motion, weights, frame_a: int = 0, frame_b: int = 0, num_frames: int = None,
            align: str = "ground", hips=None, rolemap=None, heading_window: int = 0) -> Motion:
    """B's weighted joints laid over A for a whole stretch (§6.3 layered form).

    Returns ``num_frames`` frames (default: as many as both clips have from
    ``frame_a`` / ``frame_b``): frame ``f`` mixes ``A[frame_a+f]`` with aligned
    ``B[frame_b+f]`` with ``weights`` ``(J,)``, ``(N, J)`` or ``(N,)``.  B's local
    rotations are relative to their parents, so a layered arm follows A's torso.
    Neither input is mutated.
    """
    _check_mode(align)
    _check_pair(a, b)
    frame_a = _check_frame(a, frame_a, "frame_a")
    frame_b = _check_frame(b, frame_b, "frame_b")
    avail = min(a.num_frames - frame_a, b.num_frames - frame_b)
    n = avail if num_frames is None else int(num_frames)
    if not 1 <= n <= avail:
        raise ValueError(f"overlay of {n} frames does not fit: both clips have {avail} frames from the start frames")
    J = len(a.skeleton)
    w = np.asarray(weights, dtype=float)
    if w.ndim == 1 and len(w) == J and n != J:
        w = np.broadcast_to(w, (n, J))
    elif w.ndim == 1 and len(w) == J:
        raise ValueError("ambiguous 1-D weights (as many frames as joints): pass (1, J) or (N, J)")
    bb = _align(b, frame_b, a, frame_a, align, hips, rolemap, heading_window)
    out = blend_postures(a.frames(frame_a, frame_a + n), bb.frames(frame_b, frame_b + n), w,
                         root_joint=_root_motion_joint(a, b))
    return out.replace(name=f"{a.name}+{b.name}")


# -- weights from the skeleton and the bone roles ---------------------------------------------------

def limb_weights(skeleton, joint: int, weight: float = 1.0) -> np.ndarray:
    """``(J,)`` weights: ``weight`` on ``joint`` and everything below it, 0 elsewhere."""
    w = np.zeros(len(skeleton))
    w[skeleton.descendants(int(joint))] = float(weight)
    return w


def region_weights(skeleton, *regions, rolemap=None) -> np.ndarray:
    """``(J,)`` 0/1 weights, the union of :func:`painanim.roles.body_regions` regions."""
    from . import roles

    table = roles.body_regions(skeleton, rolemap)
    unknown = [r for r in regions if r not in table]
    if unknown:
        raise ValueError(f"unknown body region(s) {unknown}; expected some of {sorted(table)}")
    w = np.zeros(len(skeleton))
    for r in regions:
        w = np.maximum(w, np.asarray(table[r], dtype=float))
    return w


def arm_weights(skeleton, side: str = "right", rolemap=None) -> np.ndarray:
    """``(J,)`` 1 on one arm from the clavicle (or upper arm) down to the fingers."""
    if side not in ("right", "left"):
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    s = side[0]
    for role in (f"clavicle_{s}", f"upper_arm_{s}"):
        j = role_index(skeleton, role, rolemap)
        if j is not None:
            return limb_weights(skeleton, j)
    raise ValueError(f"no {side} arm found among the bone roles of this skeleton; set the roles by hand")


def walk_and_wave(walk: Motion, wave: Motion, side: str = "right", frame_walk: int = 0, frame_wave: int = 0,
                  num_frames: int = None, rolemap=None) -> Motion:
    """The paper's §6.3 example: ``walk`` with the waving arm of ``wave`` laid on it.

    ``p = 1`` on the waving arm from the clavicle to the fingers, 0 elsewhere: legs,
    root and torso are the walk's exactly, the arm's local rotations the wave's.
    Neither input is mutated.
    """
    w = arm_weights(walk.skeleton, side, rolemap)
    return overlay(walk, wave, w, frame_walk, frame_wave, num_frames, align="ground", rolemap=rolemap)
