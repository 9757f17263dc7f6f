"""The animator's-eye figures of a result (docs/design.md §8), measured on world positions.

Every length threshold is for a 1.7 m body: it is multiplied by ``u = figure height / 1.7``
(the result's :meth:`Motion.figure_height`), so the figures work in metres, centimetres
and CMU units alike; speeds and accelerations are per second.  Definitions:

* **Foot points** (:func:`painanim.contacts.foot_points`): ankle, toe joint and toe tip
  of each foot.  **Stance** (:func:`stance`): a run of at least ``STANCE_SECONDS`` in which
  a foot point is within ``STANCE_BAND`` of its low level (its 5th-percentile height over
  the frames measured) and its 3-D speed is below ``STANCE_SPEED``.
* **Slide**: the largest horizontal distance between two frames of one stance of one
  point; over the limit when more than ``SLIDE_TIE`` beyond it (a stage that plays its
  source's frames measures their slide again, equal but for rounding).  **Glide**: per
  frame, the horizontal speed of the most planted foot point (the slowest one in stance);
  the stage's figure is its mean over the frames with a stance.
* **Floor**: the median over stance frames of the lowest foot point in stance, per stage,
  minus the reaction clip's own floor measured the same way (``floor``); ``floor_lowest``
  the deepest such frame, likewise.  Limit ``FLOOR_LIMIT`` from the reaction's floor, or
  from the floor of the source frames feeding the stage (``source_floor``, the nearer
  clip's: the source's own drift, a seated clip's heels); no stance frame deeper than the
  limit below the floor (or below the sources' deepest).
* **Sources**: a stage is compared with the clips that feed it (``source_frames``): for
  each clip the span of its frames the stage shows, measured the same way; the allowance
  is the larger of the clips' figures.  The source's slide is that of its stance runs cut
  where the stage jumps (a loop transition, a walk cycle's jump), so a stance is judged on
  the frames actually shown.
* **Head**: a sphere of radius ``HEAD_RADIUS`` centred ``HEAD_RADIUS`` up the head bone
  (towards its child or End Site) from the head joint; **torso**: a capsule from the pelvis
  to the neck of radius ``TORSO_RADIUS``.  The reaching arm (upper arm, forearm, the hand
  and every bone below it out to the End Sites) is taken over the hand stages; head
  clearance = the exact distance of its bone segments to the sphere's surface, torso
  clearance that of ``ARM_SAMPLES`` points per bone to the capsule's (negative: inside).
  Any bone inside the head fails; inside the torso by more than ``TORSO_MARGIN`` fails.
* **Frozen**: per body group (trunk = spine, neck and head; each arm; each leg) the
  longest run of frames on which every joint's local angular speed is below
  ``FROZEN_SPEED`` while a clip feeding the frame moves that group (limit
  ``FROZEN_SECONDS``).
* **Release**: the peak wrist speed of the reaching arm over ``hand_release`` over the
  peak of the same wrist in the source frames feeding it (one frame either side, as a
  speed is a difference; limit ``RELEASE_LIMIT``).
* **Boundary acceleration**: at each stage's first frame (but the first stage's), the
  largest joint acceleration over the result frames within ``WINDOW_FRAMES`` of it, over
  the largest in the source frames feeding those frames widened by as much (limit
  ``BOUNDARY_LIMIT``).
* **Loop repetition** (:func:`loop_repeats`): windows of ``REPEAT_SECONDS`` of the hurt
  loop's root-relative, heading-free positions that move at least ``REPEAT_MOVE`` and
  reappear later (not overlapping) with every joint within ``REPEAT_GAP``, searched over
  the loop's first ``REPEAT_MAX_SECONDS``.
* **Travel**: in ``lower_return`` and ``return``, while the root's ground speed (over
  ``TRAVEL_SECONDS`` either side) exceeds ``TRAVEL_SPEED``, the largest angle between the
  travel direction and the facing (:func:`painanim.anatomy.facing`); compared with the
  walk's own over the frames feeding the stage (limit ``TRAVEL_LIMIT``).
* **Lean**: the trunk's forward lean (pelvis to neck against the up axis, positive
  towards the facing), degrees, the stage's median; the walk's own over its frames
  (``walk_lean``) for comparison.

Nothing here mutates its inputs.
"""

from __future__ import annotations

import math

import numpy as np

from . import anatomy, contacts, quat, roles
from .body import segment_distance
from .motion import Motion
from .report import Boundary, FrozenGroup, Quality, StageQuality

STANCE_SECONDS = 0.1
STANCE_BAND = 0.03       # m, 1.7 m body
STANCE_SPEED = 0.4       # m/s
FLOOR_LIMIT = 0.015      # m
SLIDE_LIMIT = 0.02       # m (or the source's own)
SLIDE_TIE = 1e-4         # m: a stage playing its source's frames measures their slide to rounding
GLIDE_LIMIT = 1.2        # x the source's
HEAD_RADIUS = 0.085      # m
TORSO_RADIUS = 0.10      # m
TORSO_MARGIN = 0.02      # m
ARM_SAMPLES = 5
FROZEN_SPEED = 1.0       # deg/s
FROZEN_SECONDS = 0.25
RELEASE_LIMIT = 1.2
BOUNDARY_LIMIT = 1.5
WINDOW_FRAMES = 8        # at 30 fps (scaled with the rate)
REPEAT_SECONDS = 0.5
REPEAT_MOVE = 0.03       # m
REPEAT_GAP = 0.01        # m
REPEAT_MAX_SECONDS = 20.0  # the loop's first 20 s are searched
TRAVEL_SECONDS = 0.25
TRAVEL_SPEED = 0.3       # m/s
TRAVEL_LIMIT = 30.0      # deg
GROUPS = ("trunk", "left_arm", "right_arm", "left_leg", "right_leg")
WALK_STAGES = ("lower_return", "return")


def _runs(mask: np.ndarray) -> list:
    """``(start, stop)`` of each run of True in a 1-D bool array."""
    m = np.concatenate(([False], np.asarray(mask, dtype=bool), [False]))
    edges = np.flatnonzero(m[1:] != m[:-1])
    return list(zip(edges[::2].tolist(), edges[1::2].tolist()))


def _column_runs(mask: np.ndarray) -> tuple:
    """``(columns, starts, stops)``: every run of True in each column of a ``(F, P)`` bool
    array, column by column, each column's runs in frame order (one pass)."""
    m = np.zeros((mask.shape[0] + 2, mask.shape[1]), dtype=bool)
    m[1:-1] = mask
    col, edge = np.nonzero((m[1:] != m[:-1]).T)
    return col[::2], edge[::2], edge[1::2]


def _speed(pts: np.ndarray, fps: float) -> np.ndarray:
    """Per-frame speed of ``(F, ..., 3)`` points (central differences), per second."""
    if len(pts) < 2:
        return np.zeros(pts.shape[:-1])
    return np.linalg.norm(np.gradient(pts, axis=0), axis=-1) * fps


def _low_level(h: np.ndarray) -> np.ndarray:
    """``(P,)`` the 5th percentile of each column of ``h`` ``(F, P)``, ``F >= 1``: the
    value ``np.percentile(h, 5, axis=0)`` gives (its linear interpolation between two
    order statistics, NaN for a column with a NaN), from one partial sort."""
    n = len(h)
    v = (n - 1) * (5 / 100)
    lo = int(np.floor(v))
    if lo >= n - 1:
        return np.array(h[-1], dtype=float)
    part = np.partition(h, np.unique([lo, lo + 1, n - 1]), axis=0)
    a, b, t = part[lo], part[lo + 1], v - lo
    diff = b - a
    out = b - diff * (1 - t) if t >= 0.5 else a + diff * t
    return np.where(np.isnan(part[-1]), part[-1], out)


def stance(pts: np.ndarray, up: int, fps: float, u: float) -> np.ndarray:
    """``(F, P)`` bool: which foot points are in stance on each frame (module doc) among
    the foot points ``pts`` ``(F, P, 3)``; ``up`` the up axis index, ``u`` the length
    scale.  Does not mutate ``pts``."""
    if len(pts) == 0:
        return np.zeros(pts.shape[:2], dtype=bool)
    h = pts[..., up]
    low = _low_level(h)
    ok = (h - low <= STANCE_BAND * u) & (_speed(pts, fps) < STANCE_SPEED * u)
    need = max(1, int(round(STANCE_SECONDS * fps)))
    col, a, b = _column_runs(ok)
    long = b - a >= need
    edges = np.zeros((ok.shape[0] + 1, ok.shape[1]), dtype=np.int64)
    np.add.at(edges, (a[long], col[long]), 1)
    np.add.at(edges, (b[long], col[long]), -1)
    return np.cumsum(edges[:-1], axis=0) > 0


def _ground(v: np.ndarray, up: int) -> np.ndarray:
    g = np.array(v, dtype=float)
    g[..., up] = 0.0
    return g


def feet_figures(pts: np.ndarray, up: int, fps: float, u: float, st: np.ndarray = None) -> dict:
    """``floor`` (median lowest stance height, None without stance), ``floor_lowest``,
    ``slide`` and ``glide`` (module doc) of foot points ``(F, P, 3)``; ``st`` their
    :func:`stance`, when known."""
    st = stance(pts, up, fps, u) if st is None else st
    out = {"floor": None, "floor_lowest": None, "slide": 0.0, "glide": 0.0}
    if not st.any():
        return out
    h = np.where(st, pts[..., up], np.inf)
    any_st = st.any(axis=1)
    low = h.min(axis=1)[any_st]
    out["floor"], out["floor_lowest"] = float(np.median(low)), float(low.min())
    g = _ground(pts, up)
    out["slide"] = _slide(g, st)
    gs = np.where(st, _speed(g, fps), np.inf).min(axis=1)
    out["glide"] = float(gs[any_st].mean())
    return out


def _slide(g: np.ndarray, st: np.ndarray) -> float:
    """The largest horizontal extent of one stance run of one point: ``g`` ``(F, P, 3)``
    ground positions, ``st`` ``(F, P)`` stance.  Runs in column then frame order; a run
    whose bounding box's diagonal is no more than the largest extent so far is skipped
    (its extent cannot be more).  The extents of the runs likely to count are measured
    together (:func:`_widths`), any other one on its own (:func:`_diameter`)."""
    col, a, b = _column_runs(st)
    if len(col) == 0:
        return 0.0
    F = len(g)
    flat = np.concatenate((np.swapaxes(g, 0, 1).reshape(-1, 3), np.zeros((1, 3))))
    bounds = np.stack((col * F + a, col * F + b), axis=1).ravel()
    lows = np.minimum.reduceat(flat, bounds, axis=0)[::2]
    highs = np.maximum.reduceat(flat, bounds, axis=0)[::2]
    box = np.linalg.norm(highs - lows, axis=1)
    # Every run's extent is at least its box's widest side: runs whose box diagonal is
    # below the widest side of any run are rarely measured.
    likely = np.flatnonzero((box >= 0.999 * (highs - lows).max()) & (b - a <= 200))
    width = dict(zip(likely.tolist(), _widths(flat, col[likely] * F + a[likely], b[likely] - a[likely]).tolist()))
    slide = 0.0
    for k, (lo, hi) in enumerate(zip(lows.tolist(), highs.tolist())):
        if math.dist(lo, hi) > slide:   # the box's diagonal bounds every distance
            d = width[k] if k in width else _diameter(g[a[k]:b[k], col[k]])
            slide = max(slide, d)
    return slide


_PAIRS = {}


def _widths(flat: np.ndarray, first: np.ndarray, count: np.ndarray) -> np.ndarray:
    """:func:`_diameter` of each run of ``count`` (at most 200) rows of ``flat`` ``(N, 3)``
    from row ``first``, all at once and to the same rounding."""
    if len(count) == 0:
        return np.zeros(0)
    idx = []
    for f0, n in zip(first.tolist(), count.tolist()):
        if n not in _PAIRS:
            _PAIRS[n] = np.stack(np.triu_indices(n))
        idx.append(_PAIRS[n] + f0)
    ij = np.concatenate(idx, axis=1)
    d = flat[ij[0]] - flat[ij[1]]
    sq = d * d
    sq = (sq[:, 0] + sq[:, 1]) + sq[:, 2]      # the order np.linalg.norm sums in
    starts = np.cumsum([0] + [x.shape[1] for x in idx[:-1]])
    return np.sqrt(np.maximum.reduceat(sq, starts))


def _played_slide(clip: Clip, frames, span: tuple, u: float, st: np.ndarray = None) -> float:
    """The source's own slide over the stretches of ``span`` a stage plays without a jump
    (runs of result frames whose source frame advances by at most 1.5 frames): stance as
    over the whole span (``st``, when known), each stance run cut where the stage jumps."""
    a, b = span
    pts = clip.feet[a:b]
    up = clip.motion.up_index
    st = stance(pts, up, clip.motion.fps, u) if st is None else st
    g = _ground(pts, up)
    f = np.asarray(frames, dtype=float)
    ok = np.isfinite(f)
    cut = ~ok[1:] | ~ok[:-1] | (np.abs(np.diff(f)) > 1.5)
    starts = np.concatenate([[0], np.flatnonzero(cut) + 1]).tolist()
    ends = np.concatenate([np.flatnonzero(cut) + 1, [len(f)]]).tolist()
    slide = 0.0
    for r0, r1 in zip(starts, ends):
        sp = clip.span(f[r0:r1])
        if sp is not None:
            slide = max(slide, _slide(g[sp[0] - a:sp[1] - a], st[sp[0] - a:sp[1] - a]))
    return slide


def _span_feet(clip: Clip, span: tuple, u: float) -> tuple:
    """``(stance, feet_figures)`` of the clip's frames ``span`` (half-open), measured once
    per span and scale."""
    cache = _clip_lazy(clip, "_span_feet", dict)
    key = (span, u)
    if key not in cache:
        pts = clip.feet[span[0]:span[1]]
        st = stance(pts, clip.motion.up_index, clip.motion.fps, u)
        cache[key] = st, feet_figures(pts, clip.motion.up_index, clip.motion.fps, u, st)
    return cache[key]


_DIRECTIONS = np.stack([np.cos(np.linspace(0, np.pi, 64, endpoint=False)),
                        np.sin(np.linspace(0, np.pi, 64, endpoint=False))], axis=1)


def _diameter(q: np.ndarray) -> float:
    """The largest distance between two of the points ``q`` ``(n, 3)`` (one coordinate
    zero): exact up to 200 points, else among the extreme points in 64 directions (the
    diameter to within 0.03 %)."""
    if len(q) > 200:
        nz = [c for c in range(3) if np.ptp(q[:, c]) > 0][:2]
        nz += [c for c in range(3) if c not in nz][:2 - len(nz)]   # two columns, a constant one if need be
        proj = q[:, nz] @ _DIRECTIONS.T
        q = q[np.unique(np.concatenate((proj.argmin(axis=0), proj.argmax(axis=0))))]
    return float(np.linalg.norm(q[:, None] - q[None], axis=-1).max())


class Clip:
    """A clip measured once: world positions, foot points, local angular speeds per group."""

    def __init__(self, motion: Motion, world=None, groups=None, kind: str = ""):
        self.motion = motion
        self.kind = kind
        self.world = world if world is not None else motion.forward_kinematics()
        self.pos = self.world[0]
        self.feet = contacts.foot_points(motion, self.world)
        self.groups = groups if groups is not None else body_groups(motion)
        angles = _joint_angles(motion)
        self.still = {g: group_speed(motion, j, angles) < FROZEN_SPEED for g, j in self.groups.items()}
        self.acc = _acceleration(self.pos, motion.fps)

    def span(self, frames) -> tuple | None:
        """``(lo, hi)`` (half-open) of the clip frames among ``frames`` (NaN: none)."""
        f = np.asarray(frames, dtype=float)
        f = f[np.isfinite(f)]
        if len(f) == 0:
            return None
        n = self.motion.num_frames
        return int(np.clip(np.floor(f.min()), 0, n - 1)), int(np.clip(np.ceil(f.max()), 0, n - 1)) + 1


def body_groups(motion: Motion) -> dict:
    """``group -> joint indices`` for :data:`GROUPS` (from :func:`roles.body_regions`)."""
    reg = roles.body_regions(motion.skeleton)
    trunk = np.maximum(reg["spine"], reg["head_neck"])
    parts = {"trunk": trunk, "left_arm": reg["left_arm"], "right_arm": reg["right_arm"],
             "left_leg": reg["left_leg"], "right_leg": reg["right_leg"]}
    return {g: np.flatnonzero(w > 0) for g, w in parts.items()}


def _joint_angles(motion: Motion) -> np.ndarray:
    """``(F-1, J)`` each joint's local rotation angle (degrees) from each frame to the next."""
    q = motion.rotations
    dot = np.abs(np.sum(q[1:] * q[:-1], axis=-1)).clip(0.0, 1.0)
    return np.degrees(2.0 * np.arccos(dot))


def group_speed(motion: Motion, joints, angles=None) -> np.ndarray:
    """``(F,)`` the largest local angular speed (deg/s) of ``joints``, frame to frame
    (the last frame repeats the one before); zeros without joints or frames.
    ``angles``: the motion's :func:`_joint_angles`, when known."""
    joints = np.asarray(joints, dtype=np.int64)
    F = motion.num_frames
    if F < 2 or len(joints) == 0:
        return np.zeros(F)
    angles = _joint_angles(motion) if angles is None else angles
    speed = angles[:, joints].max(axis=1) * motion.fps
    return np.concatenate((speed, speed[-1:]))


def _acceleration(pos: np.ndarray, fps: float) -> np.ndarray:
    """``(F,)`` largest joint acceleration per frame (zero at the ends)."""
    out = np.zeros(len(pos))
    if len(pos) >= 3:
        out[1:-1] = np.linalg.norm(pos[2:] - 2.0 * pos[1:-1] + pos[:-2], axis=-1).max(axis=1) * fps * fps
    return out


def window_mask(n: int, frames: np.ndarray, window: int) -> np.ndarray:
    """``(n,)`` bool: True within ``window`` frames of any of the integer ``frames``
    (clipped to ``0 .. n-1``), one pass whatever the number of frames."""
    lo = np.maximum(frames - window, 0)
    hi = np.minimum(frames + window + 1, n)
    keep = hi > lo
    edges = np.zeros(n + 1, dtype=np.int64)
    np.add.at(edges, lo[keep], 1)
    np.add.at(edges, hi[keep], -1)
    return np.cumsum(edges[:-1]) > 0


def _near(values: np.ndarray, frames, win: int) -> float:
    """The largest of ``values`` within ``win`` frames of any finite frame in ``frames``."""
    f = np.asarray(frames, dtype=float).ravel()
    f = np.unique(np.round(f[np.isfinite(f)]).astype(np.int64))
    if len(f) == 0 or len(values) == 0:
        return 0.0
    mask = window_mask(len(values), f, win)
    return float(values[mask].max()) if mask.any() else 0.0


def _clip_lazy(clip: Clip, name: str, make):
    if not hasattr(clip, name):
        setattr(clip, name, make())
    return getattr(clip, name)


def facing_and_lean(clip: Clip) -> tuple:
    """``(facing (F, 3), lean (F,) degrees)`` of a clip, computed once (module doc)."""
    def make():
        m = clip.motion
        fps = m.fps
        fwd = anatomy.facing(m, world=clip.world, window=max(1, int(round(TRAVEL_SECONDS * fps))))
        rm = roles.detect(m.skeleton)
        top = next((j for r in ("neck", "chest", "head") if (j := rm.index(r, m.skeleton)) is not None), None)
        if top is None:
            return fwd, np.zeros(m.num_frames)
        v = clip.pos[:, top] - clip.pos[:, m.hips_index()]
        return fwd, np.degrees(np.arctan2(np.sum(v * fwd, axis=-1), v @ m.up_vector))
    return _clip_lazy(clip, "_facing_lean", make)


def travel_angles(clip: Clip, u: float) -> np.ndarray:
    """``(F,)`` degrees between the root's ground travel and the facing; NaN where the
    ground speed is below ``TRAVEL_SPEED`` (module doc)."""
    def make():
        m = clip.motion
        h = max(1, int(round(TRAVEL_SECONDS * m.fps)))
        root = _ground(clip.pos[:, m.hips_index()], m.up_index)
        idx = np.arange(len(root))
        a, b = np.maximum(idx - h, 0), np.minimum(idx + h, len(root) - 1)
        dt = np.maximum(b - a, 1) / m.fps
        vel = (root[b] - root[a]) / dt[:, None]
        speed = np.linalg.norm(vel, axis=-1)
        fwd, _ = facing_and_lean(clip)
        cos = np.sum(vel * fwd, axis=-1) / np.maximum(speed, 1e-300)
        ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
        return np.where(speed > TRAVEL_SPEED * u, ang, np.nan)
    return _clip_lazy(clip, "_travel", make)


def _nanmax(x) -> float | None:
    x = np.asarray(x, dtype=float)
    return float(np.nanmax(x)) if np.isfinite(x).any() else None


def stage_figures(res: Clip, stage, sources, u: float) -> StageQuality:
    """The stage's feet, lean and travel figures and its sources' (module doc).
    ``sources``: ``[(Clip, (F, 2) frames it feeds per result frame)]``."""
    name, lo, hi = stage[0], int(stage[1]), int(stage[2])
    m = res.motion
    up = m.up_index
    f = feet_figures(res.feet[lo:hi + 1], up, m.fps, u)
    _, lean = facing_and_lean(res)
    src_slide, src_glide, src_travel, src_floor = [], [], [], []
    for clip, frames in sources:
        span = clip.span(frames[lo:hi + 1, 0])
        if span is None:
            continue
        a, b = span
        sst, sf = _span_feet(clip, span, u)
        if sf["floor"] is not None:
            src_slide.append(_played_slide(clip, frames[lo:hi + 1, 0], span, u, sst))
            src_glide.append(sf["glide"])
            src_floor.append((sf["floor"], sf["floor_lowest"]))
        if name in WALK_STAGES and clip.kind == "walk":
            src_travel.append(_nanmax(travel_angles(clip, u)[a:b]))
    travel = _nanmax(travel_angles(res, u)[lo:hi + 1]) if name in WALK_STAGES else None
    src_travel = [t for t in src_travel if t is not None]
    near = min(src_floor, key=lambda x: abs(x[0] - f["floor"])) if src_floor and f["floor"] is not None else None
    return StageQuality(stage=name, first=lo, last=hi, floor=f["floor"], floor_lowest=f["floor_lowest"],
                        source_floor=None if near is None else near[0],
                        source_floor_lowest=min(x[1] for x in src_floor) if src_floor else None,
                        slide=f["slide"], source_slide=max(src_slide) if src_slide else None, glide=f["glide"],
                        source_glide=max(src_glide) if src_glide else None,
                        lean=float(np.median(lean[lo:hi + 1])) if hi >= lo else 0.0,
                        travel_angle=travel, source_travel_angle=max(src_travel) if src_travel else None)


def frozen_groups(res: Clip, sources, body_stages) -> list:
    """:class:`FrozenGroup` per group: its longest still run while a feeding clip moves."""
    out = []
    F = res.motion.num_frames
    for g, still in res.still.items():
        moving_src = np.zeros(F, dtype=bool)
        fed = np.zeros(F, dtype=bool)
        for clip, frames in sources:
            f = frames[:, 0]
            ok = np.isfinite(f)
            idx = np.clip(np.round(np.where(ok, f, 0)).astype(np.int64), 0, clip.motion.num_frames - 1)
            moving_src |= ok & ~clip.still[g][idx]
            fed |= ok
        frozen = still & (moving_src | ~fed)
        best = max(_runs(frozen), key=lambda r: r[1] - r[0], default=(0, 0))
        stage = next((s[0] for s in body_stages if s[1] <= best[0] <= s[2]), "")
        out.append(FrozenGroup(group=g, seconds=(best[1] - best[0]) / res.motion.fps, frame=int(best[0]),
                               stage=stage if best[1] > best[0] else ""))
    return out


def _head_axis(sk, head: int) -> np.ndarray:
    """Unit vector up the head bone in the head's frame: to its longest child, else its
    End Site, else on along the neck (the head's offset from its parent: a zero-length
    End Site, as LaFAN1's, whose rest is not upright), else the rest pose's up from the
    pelvis to the head."""
    kids = sk.children(head)
    cand = [sk.offsets[c] for c in kids] + ([sk.end_sites[head]] if not np.isnan(sk.end_sites[head]).any() else [])
    cand = [c for c in cand if np.linalg.norm(c) > 0]
    if cand:
        v = max(cand, key=np.linalg.norm)
    elif head > 0 and np.linalg.norm(sk.offsets[head]) > 0:
        v = sk.offsets[head]
    else:
        rest = sk.rest_positions()
        v = rest[head] - rest[0]
    n = np.linalg.norm(v)
    return v / n if n > 0 else np.array([0.0, 0.0, 1.0])


def arm_segments(motion: Motion, world, side: str, frames: slice) -> tuple:
    """``(A, B)``, each ``(F', S, 3)``: the ``side`` arm's bones (upper arm, forearm, the hand
    and everything below it to the End Sites) as segments from ``A`` to ``B``."""
    pos = world[0][frames]
    sk = motion.skeleton
    ua, fa, hand = anatomy.arm_joints(sk, side)
    ends = motion.end_site_positions((world[0][frames], world[1][frames]))
    segs = [(pos[:, ua], pos[:, fa]), (pos[:, fa], pos[:, hand])]
    for j in sk.descendants(hand):
        if j != hand:
            segs.append((pos[:, sk.parents[j]], pos[:, j]))
        if not np.isnan(sk.end_sites[j]).any():
            segs.append((pos[:, j], ends[:, j]))
    return np.stack([a for a, _ in segs], axis=1), np.stack([b for _, b in segs], axis=1)


def arm_samples(motion: Motion, world, side: str, frames: slice) -> np.ndarray:
    """``(F', S, 3)`` points along :func:`arm_segments`, ``ARM_SAMPLES`` per bone."""
    return _samples(*arm_segments(motion, world, side, frames))


def _samples(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``ARM_SAMPLES`` points along each segment ``a``-``b`` ``(F', S, 3)``, as ``(F', S', 3)``."""
    t = np.linspace(0.0, 1.0, ARM_SAMPLES)[None, None, :, None]
    pts = a[:, :, None] + t * (b - a)[:, :, None]
    return pts.reshape(len(a), -1, 3)


def clearances(res: Clip, side: str, frames: slice, u: float) -> tuple:
    """``(head, torso)``: per frame ``(F',)`` the reaching arm's least distance to the
    head sphere's and to the torso capsule's surface (negative: inside)."""
    m = res.motion
    sk = m.skeleton
    rm = roles.detect(sk)
    head = rm.index("head", sk)
    if head is None:
        return None, None
    neck = next((j for r in ("neck", "chest") if (j := rm.index(r, sk)) is not None), head)
    a, b = arm_segments(m, res.world, side, frames)
    pos, rot = res.world[0][frames], res.world[1][frames]
    centre = (pos[:, head] + HEAD_RADIUS * u * quat.rotate(rot[:, head], _head_axis(sk, head)))[:, None]
    head_c = (segment_distance(a, b, centre, centre) - HEAD_RADIUS * u).min(axis=1)
    pts = _samples(a, b)
    d = segment_distance(pts, pts, pos[:, m.hips_index()][:, None], pos[:, neck][:, None])
    return head_c, (d - TORSO_RADIUS * u).min(axis=1)


def release_figures(res: Clip, sources, side: str, stage) -> tuple:
    """``(result peak wrist speed, source peak)`` over ``hand_release`` (module doc)."""
    wrist = anatomy.arm_joints(res.motion.skeleton, side)[2]
    lo, hi = int(stage[1]), int(stage[2])
    peak = float(_speed(res.pos[:, wrist], res.motion.fps)[lo:hi + 1].max())
    ref = max((_near(_speed(c.pos[:, wrist], c.motion.fps), fr[lo:hi + 1], 1) for c, fr in sources), default=0.0)
    return peak, ref


def window_frames(fps: float) -> int:
    """``WINDOW_FRAMES`` (at 30 fps) at ``fps``."""
    return max(1, int(round(WINDOW_FRAMES * fps / 30.0)))


def boundaries(res: Clip, sources, stages) -> list:
    """:class:`Boundary` at each stage's first frame but the timeline's first (module doc)."""
    win = window_frames(res.motion.fps)
    F = res.motion.num_frames
    out = []
    for name, first, last in stages:
        if first <= 0 or last < first or first >= F:
            continue
        a, b = max(0, first - win), min(F - 1, first + win)
        acc = float(res.acc[a:b + 1].max())
        ref = max((_near(c.acc, fr[a:b + 1], win) for c, fr in sources), default=0.0)
        ratio = acc / ref if ref > 0 else (0.0 if acc == 0 else float("inf"))
        out.append(Boundary(stage=name, frame=int(first), acceleration=acc, source_acceleration=ref, ratio=ratio))
    return out


def _root_relative(res: Clip, lo: int, hi: int) -> np.ndarray:
    """``(n, J, 3)`` positions of frames ``lo .. hi`` relative to the root-motion joint,
    in each frame's own (unsmoothed) facing, left and up axes."""
    m = res.motion
    up = m.up_vector
    fwd = anatomy.facing(m.frames(lo, hi + 1), world=(res.pos[lo:hi + 1], res.world[1][lo:hi + 1]))
    side = np.cross(up, fwd)
    rel = res.pos[lo:hi + 1] - res.pos[lo:hi + 1, m.hips_index()][:, None]
    return np.stack([np.sum(rel * fwd[:, None], axis=-1), np.sum(rel * side[:, None], axis=-1), rel @ up], axis=-1)


def _key_joints(motion: Motion) -> list:
    rm = roles.detect(motion.skeleton)
    keys = ("head", "chest", "hand_l", "hand_r", "forearm_l", "forearm_r", "foot_l", "foot_r", "shin_l", "shin_r")
    found = [j for r in keys if (j := rm.index(r, motion.skeleton)) is not None]
    return found or list(range(len(motion.skeleton)))


def loop_repeats(res: Clip, lo: int, hi: int, u: float) -> tuple:
    """``(windows, first frame or None)``: how many ``REPEAT_SECONDS`` windows of frames
    ``lo .. hi`` (at most ``REPEAT_MAX_SECONDS`` of them) move at least ``REPEAT_MOVE``
    and reappear later (not overlapping) with every joint within ``REPEAT_GAP`` (module
    doc).  Candidates come from a necessary condition on a few key joints (a Gram
    matrix), then each is checked on every joint."""
    w = max(2, int(round(REPEAT_SECONDS * res.motion.fps)))
    hi = min(hi, lo + int(round(REPEAT_MAX_SECONDS * res.motion.fps)) - 1)
    n = hi - lo + 1
    if n < 2 * w:
        return 0, None
    rel = _root_relative(res, lo, hi)
    moving = np.zeros(n - w + 1, dtype=bool)
    for k in range(1, w):
        d = np.linalg.norm(rel[k:] - rel[:-k], axis=-1).max(axis=1)  # frame i to i + k
        moving |= d[:n - w + 1] >= REPEAT_MOVE * u
    key = rel[:, _key_joints(res.motion)].reshape(n, -1)
    sq = np.sum(key * key, axis=1)
    d2 = sq[:, None] + sq[None] - 2.0 * (key @ key.T)
    # Every key joint within the gap => the key vector within sqrt(K) gaps (plus rounding).
    cand = d2 <= (np.sqrt(key.shape[1] / 3.0) * REPEAT_GAP * u) ** 2 * 1.01 + 1e-9 * float(sq.max())
    span = 1
    while span < w:                       # cand[i, j]: frames i.., j.. agree for `span` frames
        s = min(span, w - span)
        cand = cand[:-s, :-s] & cand[s:, s:]
        span += s
    ii, jj = np.nonzero(np.triu(cand, k=w) & moving[:, None])
    steps = np.arange(w)
    hit = np.zeros(len(moving), dtype=bool)
    # Each window's candidates in rounds (its k-th candidate in round k), so a window
    # found repeated early is not checked again: a loop of a few seconds of material has
    # thousands of candidate pairs and most windows repeat at their first.
    rank = np.arange(len(ii)) - np.searchsorted(ii, ii)
    for k in range(int(rank.max()) + 1 if len(ii) else 0):
        sel = (rank == k) & ~hit[ii]
        for c in range(0, int(sel.sum()), 2048):
            i, j = ii[sel][c:c + 2048], jj[sel][c:c + 2048]
            gap = np.linalg.norm(rel[i[:, None] + steps] - rel[j[:, None] + steps], axis=-1).max(axis=(1, 2))
            hit[i[gap < REPEAT_GAP * u]] = True
    first = np.flatnonzero(hit)
    return int(len(first)), (lo + int(first[0]) if len(first) else None)


def measure(final: Motion, stages, walk_frames, reaction_frames, walk: Motion, reaction: Motion, side: str, *,
            world=None, walk_world=None, reaction_world=None) -> Quality:
    """The §8 figures of ``final`` (module doc) as a :class:`Quality` record.

    ``stages``: ``(name, first, last)`` result frames (body and hand stages);
    ``walk_frames`` / ``reaction_frames``: ``(F, 2)`` the walk and reaction frames feeding
    each result frame (shown, incoming; NaN where none) on ``walk`` and ``reaction``
    (prepared: result skeleton and rate, unaligned); ``side``: the reaching hand.  Worlds
    are optional precomputed ``forward_kinematics()``.  Lengths in the motion's unit,
    ``unit_scale`` being the unit per metre of a 1.7 m body.  Does not mutate its inputs.
    """
    u = final.figure_height() / 1.7
    res = Clip(final, world, kind="result")
    win = window_frames(final.fps) + 1
    (wc, wf), (rc, rf) = sources = [_used(walk, walk_frames, walk_world, res.groups, win, "walk"),
                                    _used(reaction, reaction_frames, reaction_world, res.groups, win, "reaction")]
    by_name = {s[0]: (s[0], int(s[1]), int(s[2])) for s in stages}
    body = [by_name[n] for n in ("approach", "impact", "hurt_loop", "recovery", "lower_return", "return")
            if n in by_name and by_name[n][2] >= by_name[n][1]]
    span = rc.span(rf[:, 0])
    rfloor = feet_figures(rc.feet[span[0]:span[1]], reaction.up_index, reaction.fps, u)["floor"] if span else None
    q = {"unit_scale": u, "reaction_floor": rfloor,
         "stages": [stage_figures(res, st, sources, u) for st in body]}
    for st in q["stages"]:
        if rfloor is not None and st.floor is not None:
            st.floor, st.floor_lowest = st.floor - rfloor, st.floor_lowest - rfloor
            if st.source_floor is not None:
                st.source_floor, st.source_floor_lowest = st.source_floor - rfloor, st.source_floor_lowest - rfloor
    q["frozen"] = frozen_groups(res, sources, body)
    q.update(_hand_figures(res, sources, side, by_name, u))
    q["boundaries"] = boundaries(res, sources, sorted(by_name.values(), key=lambda s: s[1]))
    q["worst_boundary_ratio"] = max((b.ratio for b in q["boundaries"]), default=0.0)
    loop = by_name.get("hurt_loop")
    q["loop_repeats"], q["loop_repeat_frame"] = loop_repeats(res, loop[1], loop[2], u) if loop else (0, None)
    walking = np.isfinite(travel_angles(wc, u))
    _, wlean = facing_and_lean(wc)
    q["walk_lean"] = float(np.median(wlean[walking])) if walking.any() else None
    out = Quality(**q, over_limit=[])
    out.over_limit = over_limit(out)
    return out


def _used(motion: Motion, frames, world, groups, margin: int, kind: str) -> tuple:
    """``(Clip, frames)`` of the part of a source clip that feeds the result (widened by
    ``margin`` frames), the frames counted from that part's first."""
    f = np.asarray(frames, dtype=float)
    ok = f[np.isfinite(f)]
    lo = int(max(0, np.floor(ok.min()) - margin)) if len(ok) else 0
    hi = int(min(motion.num_frames, np.ceil(ok.max()) + margin + 1)) if len(ok) else min(2, motion.num_frames)
    if world is not None:
        world = (world[0][lo:hi], world[1][lo:hi])
    return Clip(motion.frames(lo, hi), world, groups, kind=kind), f - lo


def _hand_figures(res: Clip, sources, side: str, by_name: dict, u: float) -> dict:
    """Clearances over the hand stages and the release's wrist speeds."""
    out = {"head_clearance": None, "head_inside_seconds": 0.0, "torso_clearance": None,
           "torso_inside_seconds": 0.0, "release_wrist_speed": None, "source_wrist_speed": None,
           "release_ratio": None}
    if "hand_reach" not in by_name or "hand_release" not in by_name:
        return out
    lo, hi = by_name["hand_reach"][1], by_name["hand_release"][2]
    head, torso = clearances(res, side, slice(lo, hi + 1), u)
    fps = res.motion.fps
    if head is not None and len(head):
        out["head_clearance"] = float(head.min())
        out["head_inside_seconds"] = float((head < 0).sum() / fps)
        out["torso_clearance"] = float(torso.min())
        out["torso_inside_seconds"] = float((torso < -TORSO_MARGIN * u).sum() / fps)
    rel = by_name["hand_release"]
    if rel[2] >= rel[1]:
        peak, ref = release_figures(res, sources, side, rel)
        out["release_wrist_speed"], out["source_wrist_speed"] = peak, ref
        out["release_ratio"] = peak / ref if ref > 0 else None
    return out


def over_limit(q: Quality) -> list:
    """Names of the figures of ``q`` over their limits (``floor:impact``, ``head``, ...)."""
    u = q.unit_scale
    bad = []
    for st in q.stages:
        lim = FLOOR_LIMIT * u
        own = st.source_floor
        if st.floor is not None and ((abs(st.floor) > lim and (own is None or abs(st.floor - own) > lim))
                                     or st.floor_lowest < min(-lim, (st.source_floor_lowest or 0.0) - lim)):
            bad.append(f"floor:{st.stage}")
        if st.slide > max(SLIDE_LIMIT * u, st.source_slide or 0.0) + SLIDE_TIE * u:
            bad.append(f"slide:{st.stage}")
        if st.source_glide is not None and st.glide > GLIDE_LIMIT * st.source_glide:
            bad.append(f"glide:{st.stage}")
        if st.travel_angle is not None and st.travel_angle > max(TRAVEL_LIMIT, st.source_travel_angle or 0.0):
            bad.append(f"travel:{st.stage}")
    bad += [f"frozen:{g.group}" for g in q.frozen if g.seconds > FROZEN_SECONDS]
    if q.head_inside_seconds > 0:
        bad.append("head")
    if q.torso_inside_seconds > 0:
        bad.append("torso")
    if q.release_ratio is not None and q.release_ratio > RELEASE_LIMIT:
        bad.append("release")
    bad += [f"boundary:{b.stage}" for b in q.boundaries if b.ratio > BOUNDARY_LIMIT]
    if q.loop_repeats:
        bad.append("loop_repeat")
    return bad
