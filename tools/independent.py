"""The motion-quality figures recomputed independently of ``painanim.quality``, on unseen inputs.

A second, deliberately plain implementation of the figures the motion-quality check uses,
from the result's world positions only (``make_it_hurt``'s ``motion``, its stages, and the
``source_frames`` with the prepared walk and reaction in ``extras``), to see what an outside
check sees.  It does not import ``painanim.quality``.  ``u`` = figure height / 1.7 m scales
every length (definitions are for a 1.7 m body); Z up, 30 fps, seconds.

Definitions (short on purpose):

* Foot points: the foot and toe joints by role and the toe's End Site.  A point is in
  stance on a frame of a span (a stage, or the source frames feeding it) when it is within
  2.5 cm of its own low level over the span (its 2nd percentile) and its horizontal speed is
  below 0.3 m/s, in runs of >= 3 frames.
* Floor (per body stage): median over the stage's frames with a stance of the lowest stance
  point's height, minus the reaction's floor (the same over the reaction frames the result
  uses).  Limit: |floor| <= 1.5 cm.  ``floor_deepest_cm``, the deepest stance frame the same
  way, is reported, not flagged: the source walks' own stance frames spread 1.5-2 cm below
  their median (CMU, Bandai).
* Slide (per stage): the largest horizontal extent (max pairwise distance) of one stance run
  of one point inside the stage.  Limit: max(2 cm, the source's own) + 2 mm (a stance run
  cut by the stage's edge measures a little differently from the source's), the source's
  own being the same figure over the walk / reaction frames that feed the stage.
* Glide (per stage): per stance frame, the horizontal speed of the slowest stance point;
  the stage's mean.  Limit: 1.2x the sources' (the larger of walk and reaction).
* Head: a sphere of radius 8.5 cm centred 8.5 cm along the head bone (head joint towards
  its longest child, else its End Site, else, both of zero length, away from the neck).  Arm bones: upper arm, forearm,
  hand and every bone below the hand to its End Sites, as segments; the exact distance of
  each segment to the centre.  Figure: seconds (all frames, both arms) a segment is inside;
  limit 0.
* Frozen: per group (trunk = spine..head relative to the pelvis; each arm = clavicle..hand
  relative to the chest; each leg = thigh..toe relative to the pelvis, all in the anchor's
  rotating frame) the longest run where every joint of the group moves < 0.5 cm/s.
  Limit 0.25 s (no allowance for a still source).
* Release: peak reaching-wrist speed in ``hand_release`` over the peak of the same wrist over
  the source frames feeding it (+-5 frames).  Limit 1.2x.
* Boundary: at each stage start (body and hand stages, not frame 0), the largest joint
  acceleration (second difference) within +-5 frames, over the sources' largest over the
  frames feeding that window (+-5).  Limit 1.5x.
* Loop repeat: windows of 0.5 s of the hurt loop, positions relative to the pelvis in the
  pelvis' heading frame; a window that moves (some joint >= 2 cm within it) repeats when a
  later, non-overlapping window has every joint of every frame within 1 cm.  Limit 0.
* Travel: in ``lower_return`` and ``return``, where the pelvis' ground speed (over +-0.25 s)
  exceeds 0.3 m/s, the angle between that velocity and the facing (the hips' left-right
  line crossed with up, averaged with the shoulders').  Limit 60 deg.

``--out DIR`` runs a grid of unseen inputs (walks on skeletons made from the shared ones,
reaction clips cut, mirrored or renamed from the shared ones) with the default, left-hand
and long-pain settings, and writes ``independent.md`` / ``independent.json``: the project's
figure (its report) next to this one, per run, and every disagreement.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "tests"))

from painanim import bvh, pipeline, quat, roles, space  # noqa: E402
from painanim.motion import Skeleton  # noqa: E402
from painanim.settings import PainSettings  # noqa: E402

DATA = REPO / "tests" / "data"
STANCE_BAND, STANCE_SPEED, STANCE_RUN = 0.025, 0.3, 3
FLOOR, SLIDE, GLIDE = 0.015, 0.02, 1.2
SLIDE_TOL = 0.002  # a stage showing the source's own frames measures its slide within this of the source's
HEAD_R = 0.085
FROZEN_SPEED, FROZEN_S = 0.005, 0.25
RELEASE, BOUNDARY, WIN = 1.2, 1.5, 5
REPEAT_S, REPEAT_GAP, REPEAT_MOVE = 0.5, 0.01, 0.02
TRAVEL_SPEED, TRAVEL_H, TRAVEL = 0.3, 0.25, 60.0
WALK_STAGES = ("lower_return", "return")


# -- helpers --------------------------------------------------------------------------------
def _runs(mask):
    m = np.concatenate(([False], np.asarray(mask, bool), [False]))
    e = np.flatnonzero(m[1:] != m[:-1])
    return list(zip(e[::2].tolist(), e[1::2].tolist()))


def _flat(v, up):
    g = np.array(v, float)
    g[..., up] = 0.0
    return g


def _role(sk, rm, r):
    return rm.index(r, sk)


class World:
    """World positions of a motion, its foot points and stance (definitions above)."""

    def __init__(self, motion, u):
        self.m, self.u, self.fps, self.up = motion, u, motion.fps, motion.up_index
        self.pos, self.rot = motion.forward_kinematics()
        sk = motion.skeleton
        self.rm = roles.detect(sk)
        self.ends = self.pos + quat.rotate(self.rot, sk.end_sites[None])
        pts = []
        for r in ("foot_l", "foot_r", "toe_l", "toe_r"):
            j = _role(sk, self.rm, r)
            if j is None:
                continue
            pts.append(self.pos[:, j])
            if r.startswith("toe") and np.isfinite(sk.end_sites[j]).all():
                pts.append(self.ends[:, j])
        self.feet = np.stack(pts, axis=1) if pts else self.pos[:, :0]

    def stance(self, lo, hi):
        """(hi-lo, P) bool: stance of each foot point over frames lo..hi-1 (its low level
        taken over those frames)."""
        feet = self.feet[lo:hi]
        h = feet[..., self.up]
        if h.size == 0:
            return np.zeros(h.shape, bool)
        low = np.percentile(h, 2, axis=0)
        g = _flat(feet, self.up)
        v = np.zeros(h.shape)
        if len(g) > 1:
            v = np.linalg.norm(np.gradient(g, axis=0), axis=-1) * self.fps
        ok = (h - low <= STANCE_BAND * self.u) & (v < STANCE_SPEED * self.u)
        out = np.zeros_like(ok)
        for p in range(ok.shape[1]):
            for a, b in _runs(ok[:, p]):
                if b - a >= STANCE_RUN:
                    out[a:b, p] = True
        return out

    def feet_figures(self, lo, hi, deepest=False):
        """(floor height or None, slide, glide) over frames lo..hi-1; with ``deepest``, the
        floor is the deepest stance frame's instead of the median."""
        st, pts = self.stance(lo, hi), self.feet[lo:hi]
        if not st.any():
            return None, 0.0, 0.0
        h = np.where(st, pts[..., self.up], np.inf).min(axis=1)
        floor = float((np.min if deepest else np.median)(h[np.isfinite(h)]))
        g = _flat(pts, self.up)
        slide = 0.0
        for p in range(st.shape[1]):
            for a, b in _runs(st[:, p]):
                q = g[a:b, p]
                slide = max(slide, float(np.linalg.norm(q[:, None] - q[None], axis=-1).max()))
        v = np.linalg.norm(np.gradient(g, axis=0), axis=-1) * self.fps if len(g) > 1 else np.zeros(st.shape)
        gl = np.where(st, v, np.inf).min(axis=1)
        return floor, slide, float(gl[np.isfinite(gl)].mean())

    def accel(self):
        a = np.zeros(len(self.pos))
        if len(self.pos) >= 3:
            d = self.pos[2:] - 2 * self.pos[1:-1] + self.pos[:-2]
            a[1:-1] = np.linalg.norm(d, axis=-1).max(axis=1) * self.fps ** 2
        return a


def _span(frames, n, pad=0):
    f = np.asarray(frames, float).ravel()
    f = f[np.isfinite(f)]
    if len(f) == 0:
        return None
    return int(max(0, np.floor(f.min()) - pad)), int(min(n, np.ceil(f.max()) + pad + 1))


# -- the figures ----------------------------------------------------------------------------
def head_centre(w: World):
    """(F, 3) the head sphere's centre (definitions above), or None without a head."""
    sk, rm = w.m.skeleton, w.rm
    h = _role(sk, rm, "head")
    if h is None:
        return None
    kids = [k for k in sk.children(h) if np.linalg.norm(sk.offsets[k]) > 1e-6]
    if kids:
        c = max(kids, key=lambda k: np.linalg.norm(sk.offsets[k]))
        axis = w.pos[:, c] - w.pos[:, h]
    elif np.isfinite(sk.end_sites[h]).all() and np.linalg.norm(sk.end_sites[h]) > 1e-6:
        axis = w.ends[:, h] - w.pos[:, h]
    else:  # no head bone (LaFAN1's zero End Site): away from the neck
        n = _role(sk, rm, "neck")
        axis = w.pos[:, h] - w.pos[:, sk.parents[h] if n is None else n]
    axis = axis / np.maximum(np.linalg.norm(axis, axis=-1, keepdims=True), 1e-12)
    return w.pos[:, h] + HEAD_R * w.u * axis


def head_depth(w: World, sides=("l", "r")):
    """(F,) how deep (m, > 0 inside) the deepest arm segment of ``sides`` is in the head
    sphere on each frame (-inf without a head or arms)."""
    sk, rm = w.m.skeleton, w.rm
    depth = np.full(len(w.pos), -np.inf)
    centre = head_centre(w)
    if centre is None:
        return depth
    r = HEAD_R * w.u
    for s in sides:
        ua, fa, hand = (_role(sk, rm, f"{x}_{s}") for x in ("upper_arm", "forearm", "hand"))
        if None in (ua, fa, hand):
            continue
        segs = [(w.pos[:, ua], w.pos[:, fa]), (w.pos[:, fa], w.pos[:, hand])]
        for j in sk.descendants(hand):
            if j != hand:
                segs.append((w.pos[:, sk.parents[j]], w.pos[:, j]))
            if np.isfinite(sk.end_sites[j]).all():
                segs.append((w.pos[:, j], w.ends[:, j]))
        for a, b in segs:
            ab = b - a
            t = np.clip(np.sum((centre - a) * ab, -1) / np.maximum(np.sum(ab * ab, -1), 1e-12), 0, 1)
            d = np.linalg.norm(a + t[:, None] * ab - centre, axis=-1)
            depth = np.maximum(depth, r - d)
    return depth


def head_inside(w: World):
    """(seconds any arm segment is inside the head sphere, deepest penetration (m, >0 inside))."""
    depth = head_depth(w)
    return float((depth > 0).sum() / w.fps), float(max(depth.max(), 0.0))


def groups(w: World):
    """group -> (anchor joint, joints) (definitions above)."""
    sk, rm = w.m.skeleton, w.rm
    pel = _role(sk, rm, "pelvis")
    pel = w.m.hips_index() if pel is None else pel
    chest = _role(sk, rm, "chest")
    out = {"trunk": (pel, [_role(sk, rm, r) for r in ("spine_lower", "spine_mid", "chest", "neck", "head")])}
    for s, name in (("l", "left"), ("r", "right")):
        arm = [_role(sk, rm, f"{x}_{s}") for x in ("clavicle", "upper_arm", "forearm", "hand")]
        out[f"{name}_arm"] = (chest if chest is not None else pel, arm)
        out[f"{name}_leg"] = (pel, [_role(sk, rm, f"{x}_{s}") for x in ("thigh", "shin", "foot", "toe")])
    return {g: (a, [j for j in js if j is not None and j != a]) for g, (a, js) in out.items()}


def frozen(w: World):
    """group -> longest still run in seconds, and its first frame."""
    out = {}
    for g, (a, js) in groups(w).items():
        if not js or len(w.pos) < 2:
            out[g] = (0.0, 0)
            continue
        rel = quat.rotate(quat.conjugate(w.rot[:, a])[:, None], w.pos[:, js] - w.pos[:, a][:, None])
        v = np.linalg.norm(np.diff(rel, axis=0), axis=-1).max(axis=1) * w.fps
        still = np.concatenate((v, v[-1:])) < FROZEN_SPEED * w.u
        best = max(_runs(still), key=lambda r: r[1] - r[0], default=(0, 0))
        out[g] = ((best[1] - best[0]) / w.fps, best[0])
    return out


def facing(w: World):
    """(F, 3) the body's forward, from the hips' and the shoulders' left-right lines."""
    sk, rm = w.m.skeleton, w.rm
    lr = np.zeros((len(w.pos), 3))
    for a, b in (("thigh_l", "thigh_r"), ("upper_arm_l", "upper_arm_r")):
        ja, jb = _role(sk, rm, a), _role(sk, rm, b)
        if ja is not None and jb is not None:
            d = _flat(w.pos[:, ja] - w.pos[:, jb], w.up)
            lr += d / np.maximum(np.linalg.norm(d, axis=-1, keepdims=True), 1e-12)
    f = np.cross(lr, w.m.up_vector)
    return f / np.maximum(np.linalg.norm(f, axis=-1, keepdims=True), 1e-12)


def travel(w: World, lo, hi):
    """Largest angle (deg) between the pelvis' ground travel and the facing in lo..hi-1 while
    faster than TRAVEL_SPEED, or None."""
    root = _flat(w.pos[:, w.m.hips_index()], w.up)
    h = max(1, int(round(TRAVEL_H * w.fps)))
    idx = np.arange(lo, hi)
    a, b = np.maximum(idx - h, 0), np.minimum(idx + h, len(root) - 1)
    vel = (root[b] - root[a]) / (np.maximum(b - a, 1) / w.fps)[:, None]
    sp = np.linalg.norm(vel, axis=-1)
    ok = sp > TRAVEL_SPEED * w.u
    if not ok.any():
        return None
    cos = np.sum(vel[ok] * facing(w)[idx[ok]], -1) / sp[ok]
    return float(np.degrees(np.arccos(np.clip(cos, -1, 1))).max())


def loop_repeats(w: World, lo, hi):
    """How many moving 0.5 s windows of frames lo..hi reappear later (definitions above)."""
    n_w = max(2, int(round(REPEAT_S * w.fps)))
    pos = w.pos[lo:hi + 1]
    n = len(pos)
    if n < 2 * n_w:
        return 0
    f = facing(w)[lo:hi + 1]
    side = np.cross(w.m.up_vector, f)
    rel = pos - pos[:, w.m.hips_index()][:, None]
    rel = np.stack([np.sum(rel * f[:, None], -1), np.sum(rel * side[:, None], -1), rel[..., w.up]], -1)
    gap = REPEAT_GAP * w.u
    # frame-to-frame "every joint within gap"
    close = np.ones((n, n), bool)
    for j in range(rel.shape[1]):
        d = np.linalg.norm(rel[:, None, j] - rel[None, :, j], axis=-1)
        close &= d < gap
    count = 0
    for i in range(n - n_w + 1):
        win = rel[i:i + n_w]
        if np.linalg.norm(win - win[0], axis=-1).max() < REPEAT_MOVE * w.u:
            continue
        ok = np.ones(n - n_w + 1 - (i + n_w), bool) if n - n_w + 1 > i + n_w else np.zeros(0, bool)
        for k in range(n_w):
            if not ok.any():
                break
            ok &= close[i + k, i + n_w + k: n - n_w + 1 + k]
        count += bool(ok.any())
    return count


def _src_worlds(result, u):
    ex = result.extras
    return {"walk": World(ex["walk"], u), "reaction": World(ex["reaction"], u)}, ex["source_frames"]


def figures(result) -> dict:
    """Every figure of a result (definitions above); lengths in cm for a 1.7 m body."""
    m = result.motion
    u = m.figure_height() / 1.7
    w = World(m, u)
    src, sf = _src_worlds(result, u)
    cols = {"walk": sf[:, 0:2], "reaction": sf[:, 2:4]}
    cm = 100.0 / u
    out = {"stages": {}}
    rs = _span(cols["reaction"], src["reaction"].m.num_frames)
    rfloor = src["reaction"].feet_figures(*rs)[0] if rs else None
    out["reaction_floor_cm"] = None if rfloor is None else rfloor * cm
    body = [s for s in result.stages if s[0] in pipeline.BODY_STAGES and s[2] >= s[1]]
    for name, lo, hi in body:
        fl, sl, gl = w.feet_figures(lo, hi + 1)
        s_sl, s_gl = [], []
        for k, c in src.items():
            sp = _span(cols[k][lo:hi + 1, 0], c.m.num_frames)
            if sp is None:
                continue
            f2, a, b = c.feet_figures(*sp)
            if f2 is not None:
                s_sl.append(a)
                s_gl.append(b)
        deep = w.feet_figures(lo, hi + 1, deepest=True)[0]
        st = {"floor_cm": None if fl is None or rfloor is None else (fl - rfloor) * cm, "slide_cm": sl * cm,
              "floor_deepest_cm": None if deep is None or rfloor is None else (deep - rfloor) * cm,
              "source_slide_cm": max(s_sl) * cm if s_sl else None, "glide": gl * cm,
              "source_glide": max(s_gl) * cm if s_gl else None,
              "travel_deg": travel(w, lo, hi + 1) if name in WALK_STAGES else None}
        out["stages"][name] = st
    out["head_inside_s"], depth = head_inside(w)
    out["head_depth_cm"] = depth * cm
    fr = frozen(w)
    out["frozen"] = {g: round(s, 2) for g, (s, _) in fr.items()}
    out["frozen_at"] = {g: int(f) for g, (_, f) in fr.items()}
    out.update(_hand_and_boundaries(result, w, src, cols))
    loop = [s for s in result.stages if s[0] == "hurt_loop"]
    out["loop_repeats"] = loop_repeats(w, loop[0][1], loop[0][2]) if loop else 0
    out["over"] = over(out)
    return out


def _near_max(values, frames, pad):
    f = np.asarray(frames, float).ravel()
    f = np.unique(np.round(f[np.isfinite(f)]).astype(int))
    mask = np.zeros(len(values), bool)
    for x in f:
        mask[max(0, x - pad):min(len(values), x + pad + 1)] = True
    return float(values[mask].max()) if mask.any() else 0.0


def _hand_and_boundaries(result, w, src, cols):
    out = {"release_ratio": None, "boundary_ratio": 0.0, "boundary_at": None, "boundaries": {}}
    side = result.report.hand
    wrist = _role(w.m.skeleton, w.rm, "hand_" + side[0])
    rel = [s for s in result.stages if s[0] == "hand_release"]
    if rel and wrist is not None:
        _, lo, hi = rel[0]
        v = np.linalg.norm(np.gradient(w.pos[:, wrist], axis=0), axis=-1) * w.fps
        ref = 0.0
        for k, c in src.items():
            cv = np.linalg.norm(np.gradient(c.pos[:, wrist], axis=0), axis=-1) * c.fps
            ref = max(ref, _near_max(cv, cols[k][lo:hi + 1], WIN))
        out["release_ratio"] = float(v[lo:hi + 1].max() / ref) if ref > 0 else None
    acc = w.accel()
    sacc = {k: c.accel() for k, c in src.items()}
    F = len(acc)
    for name, first, last in result.stages:
        if first <= 0 or first >= F or last < first:
            continue
        a, b = max(0, first - WIN), min(F, first + WIN + 1)
        ref = max(_near_max(sacc[k], cols[k][a:b], WIN) for k in src)
        r = float(acc[a:b].max() / ref) if ref > 0 else float("inf")
        out["boundaries"][name] = r
        if r > out["boundary_ratio"]:
            out["boundary_ratio"], out["boundary_at"] = r, name
    return out


def over(f: dict) -> list:
    """Names of the figures over their limits."""
    bad = []
    for name, s in f["stages"].items():
        if s["floor_cm"] is not None and abs(s["floor_cm"]) > FLOOR * 100:
            bad.append(f"floor:{name}")
        if s["slide_cm"] > max(SLIDE * 100, s["source_slide_cm"] or 0.0) + SLIDE_TOL * 100:
            bad.append(f"slide:{name}")
        if s["source_glide"] is not None and s["glide"] > GLIDE * s["source_glide"]:
            bad.append(f"glide:{name}")
        if s["travel_deg"] is not None and s["travel_deg"] > TRAVEL:
            bad.append(f"travel:{name}")
    if f["head_inside_s"] > 0:
        bad.append("head")
    bad += [f"frozen:{g}" for g, s in f["frozen"].items() if s > FROZEN_S]
    if f["release_ratio"] is not None and f["release_ratio"] > RELEASE:
        bad.append("release")
    bad += [f"boundary:{k}" for k, r in f["boundaries"].items() if r > BOUNDARY]
    if f["loop_repeats"]:
        bad.append("loop_repeat")
    return bad


# -- the project's figures, in the same shape ----------------------------------------------
def ours(result) -> dict:
    """The report's figures (painanim.quality via ``PainReport.quality``) in :func:`figures`' shape."""
    q = result.report.quality
    cm = 100.0 / q.unit_scale
    st = {}
    for s in q.stages:
        st[s.stage] = {"floor_cm": None if s.floor is None else s.floor * cm, "slide_cm": s.slide * cm,
                       "source_slide_cm": None if s.source_slide is None else s.source_slide * cm,
                       "glide": s.glide * cm, "source_glide": None if s.source_glide is None else s.source_glide * cm,
                       "travel_deg": s.travel_angle}
    b = max(q.boundaries, key=lambda x: x.ratio, default=None)
    return {"stages": st, "head_inside_s": q.head_inside_seconds,
            "head_depth_cm": None if q.head_clearance is None else max(0.0, -q.head_clearance * cm),
            "frozen": {g.group: round(g.seconds, 2) for g in q.frozen},
            "frozen_at": {g.group: g.frame for g in q.frozen},
            "release_ratio": q.release_ratio, "boundary_ratio": q.worst_boundary_ratio,
            "boundary_at": None if b is None else b.stage, "loop_repeats": q.loop_repeats,
            "boundaries": {x.stage: x.ratio for x in q.boundaries},
            "over": list(q.over_limit)}


# Tolerances for "disagree": absolute, in the figure's unit.
TOL = {"floor_cm": 1.0, "slide_cm": 2.0, "glide": 3.0, "travel_deg": 15.0, "head_inside_s": 0.1,
       "frozen": 0.15, "release_ratio": 0.15, "boundary_ratio": 0.3}


def _family(name: str) -> str:
    return name.split(":")[0]


def compare(a: dict, b: dict) -> list:
    """Disagreements between our figures ``a`` and the independent ones ``b``: a value
    differing by more than ``TOL`` or a figure flagged by one only."""
    out = []

    def num(key, x, y):
        if x is None or y is None or not np.isfinite(x) or not np.isfinite(y):
            if (x is None) != (y is None):
                out.append(f"{key}: ours {x} vs {y}")
            return
        if abs(x - y) > TOL[key.split(":")[0].split(".")[-1]]:
            out.append(f"{key}: ours {x:.2f} vs {y:.2f}")

    for name in set(a["stages"]) | set(b["stages"]):
        sa, sb = a["stages"].get(name, {}), b["stages"].get(name, {})
        for k in ("floor_cm", "slide_cm", "glide", "travel_deg"):
            num(f"{k}:{name}", sa.get(k), sb.get(k))
    for k in ("head_inside_s", "release_ratio"):
        num(k, a[k], b[k])
    for k in set(a["boundaries"]) | set(b["boundaries"]):
        num(f"boundary_ratio:{k}", a["boundaries"].get(k), b["boundaries"].get(k))
    if (a["loop_repeats"] > 0) != (b["loop_repeats"] > 0):
        out.append(f"loop_repeats: ours {a['loop_repeats']} vs {b['loop_repeats']}")
    for g in set(a["frozen"]) | set(b["frozen"]):
        num(f"frozen:{g}", a["frozen"].get(g), b["frozen"].get(g))
    oa, ob = set(a["over"]), set(b["over"])
    for x in sorted(oa ^ ob):
        who = "ours only" if x in oa else "independent only"
        out.append(f"over {x}: {who}")
    return out


# -- unseen inputs --------------------------------------------------------------------------
UE_NAMES = {"joint_Root": "root", "Hips": "pelvis", "Spine": "spine_01", "Chest": "spine_03", "Neck": "neck_01",
            "Head": "head", "Shoulder_L": "clavicle_l", "UpperArm_L": "upperarm_l", "LowerArm_L": "lowerarm_l",
            "Hand_L": "hand_l", "Shoulder_R": "clavicle_r", "UpperArm_R": "upperarm_r", "LowerArm_R": "lowerarm_r",
            "Hand_R": "hand_r", "UpperLeg_L": "thigh_l", "LowerLeg_L": "calf_l", "Foot_L": "foot_l",
            "Toes_L": "ball_l", "UpperLeg_R": "thigh_r", "LowerLeg_R": "calf_r", "Foot_R": "foot_r", "Toes_R": "ball_r"}
SCALE = {"thigh": 1.12, "calf": 1.12, "foot": 1.0, "ball": 1.0, "upperarm": 0.9, "lowerarm": 0.9, "spine": 1.05}


def renamed(motion):
    """A Bandai clip on an Unreal-style skeleton (pelvis, thigh_l, calf_l, ball_l, ...) with
    12 % longer legs, 10 % shorter arms and a 5 % longer spine (``SCALE``: each joint's
    offset, and its translation channel, scaled by its parent bone's factor; the pelvis
    height by the legs')."""
    sk = motion.skeleton
    names = [UE_NAMES.get(n, n) for n in sk.names]
    f = np.ones(len(names))
    for j in range(len(names)):
        p = sk.parents[j]
        if p >= 0:
            pn = names[p]
            f[j] = next((v for k, v in SCALE.items() if pn.startswith(k)), 1.0)
    hips = names.index("pelvis")
    f[hips] = SCALE["thigh"]
    skel = Skeleton(names=names, parents=sk.parents.copy(), offsets=sk.offsets * f[:, None],
                    end_sites=sk.end_sites.copy(), rot_orders=list(sk.rot_orders),
                    position_channels=sk.position_channels.copy(), channel_layout=sk.channel_layout)
    return motion.replace(skeleton=skel, translations=motion.translations * f[None, :, None],
                          name="bandai_ue")


def _raw(rel):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bvh.read(DATA / rel)


def unseen_walks(tmp: Path) -> dict:
    from skeleton_fixtures import as_mixamo, mirrored
    cmu, bandai = _raw("cmu/cmu_131_01_start_walk_stop.bvh"), _raw("bandai/bandai_d2_walk_normal.bvh")
    return {"cmu_mixamo": as_mixamo(cmu, tmp / "cmu_mixamo.bvh"), "bandai_mirrored": mirrored(bandai),
            "bandai_ue": renamed(bandai)}


def unseen_reactions(tmp: Path) -> dict:
    """name -> (clip, settings overrides)."""
    from skeleton_fixtures import as_mixamo, mirrored
    box, fall = _raw("assimp/boxing_hit_stagger_fall_getup.bvh"), _raw("lafan1/fallAndGetUp3_subject1.bvh")
    return {"box_stagger": (box.frames(1980, 2151), {}), "box_mirrored": (mirrored(box), {}),
            "fall_mirrored": (mirrored(fall), {}),
            "fall_mixamo_one": (as_mixamo(fall, tmp / "fall_mixamo.bvh"), {"reaction_range": (240, 420)}),
            "getup": (fall.frames(276, 420), {})}


SETTINGS = {"default": {}, "left": {"hand": "left"}, "long": {"pain_decay": 14.0}}


def _row(name, a, b):
    """One table row: per figure family the worst value of ours / independent and flags."""
    def worst(f, key):
        v = [s[key] for s in f["stages"].values() if s.get(key) is not None]
        return max(v, key=abs) if v else None

    cells = [name]
    for key in ("floor_cm", "slide_cm", "glide", "travel_deg"):
        cells.append(f"{_fmt(worst(a, key))} / {_fmt(worst(b, key))}")
    cells.append(f"{_fmt(a['head_inside_s'])} / {_fmt(b['head_inside_s'])}")
    cells.append(f"{_fmt(max(a['frozen'].values(), default=0))} / {_fmt(max(b['frozen'].values(), default=0))}")
    for key in ("release_ratio", "boundary_ratio", "loop_repeats"):
        cells.append(f"{_fmt(a[key])} / {_fmt(b[key])}")
    cells.append(", ".join(a["over"]) or "-")
    cells.append(", ".join(b["over"]) or "-")
    return "| " + " | ".join(cells) + " |"


def _fmt(v):
    if v is None:
        return "-"
    return f"{v:.0f}" if isinstance(v, int) else f"{v:.2f}" if abs(v) < 10 else f"{v:.1f}"


HEADER = ("| run | floor cm | slide cm | glide cm/s | travel deg | head in s | frozen s | release x | boundary x "
          "| loop rep | over (ours) | over (independent) |\n" + "|---" * 12 + "|\n")


def run(out: Path, walks=None, reactions=None, settings=None, sheets: bool = False) -> list:
    """The grid (module doc); returns ``[{run, ours, independent, disagree}]``."""
    out.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix="independent-"))
    ws = {k: space.to_blender(v) for k, v in unseen_walks(tmp).items() if walks is None or k in walks}
    rs = {k: (space.to_blender(v), o) for k, (v, o) in unseen_reactions(tmp).items()
          if reactions is None or k in reactions}
    rows, lines = [], []
    for rk, (reaction, extra) in rs.items():
        for wk, walk in ws.items():
            for sk in settings or SETTINGS:
                name = f"{wk}__{rk}__{sk}"
                t = time.perf_counter()
                try:
                    result = pipeline.make_it_hurt(walk, reaction, PainSettings(**{**extra, **SETTINGS[sk]}))
                except Exception as e:  # an unseen input that fails is a finding, not a crash
                    rows.append({"run": name, "error": f"{type(e).__name__}: {e}"})
                    print(f"{name}: ERROR {type(e).__name__}: {e}", flush=True)
                    continue
                a, b = ours(result), figures(result)
                dis = compare(a, b)
                rows.append({"run": name, "frames": result.report.frames, "ours": a, "independent": b,
                             "disagree": dis})
                lines.append(_row(name, a, b))
                if sheets:
                    import quality as tq
                    (out / "sheets").mkdir(exist_ok=True)
                    tq.draw_sheet(result, out / "sheets" / f"{name}.png", name)
                print(f"{name}: {time.perf_counter() - t:.1f} s; ours {a['over'] or '-'}; independent "
                      f"{b['over'] or '-'}; {len(dis)} disagreements", flush=True)
                for d in dis:
                    print("   ", d, flush=True)
    md = ["# Independent figures on unseen inputs\n", "Cells: ours (painanim.quality) / independent "
          "(tools/independent.py); worst stage value for per-stage figures.\n", HEADER + "\n".join(lines), "",
          "## Disagreements\n"]
    for r in rows:
        if r.get("error"):
            md.append(f"* {r['run']}: ERROR {r['error']}")
        for d in r.get("disagree", []):
            md.append(f"* {r['run']}: {d}")
    md.append("\n## Pass counts (runs with no flag of the family)\n")
    md.append(summary_counts(rows))
    (out / "independent.md").write_text("\n".join(md) + "\n")
    (out / "independent.json").write_text(json.dumps(rows, indent=1, default=float))
    return rows


FAMILIES = ("floor", "slide", "glide", "travel", "head", "frozen", "release", "boundary", "loop_repeat")


def summary_counts(rows) -> str:
    ok = [r for r in rows if "ours" in r]
    lines = ["| figure | pass (ours) | pass (independent) | of |", "|---|---|---|---|"]
    for fam in FAMILIES:
        pa = sum(not any(_family(x) == fam for x in r["ours"]["over"]) for r in ok)
        pb = sum(not any(_family(x) == fam for x in r["independent"]["over"]) for r in ok)
        lines.append(f"| {fam} | {pa} | {pb} | {len(ok)} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "out" / "independent"))
    ap.add_argument("--walks", nargs="*")
    ap.add_argument("--reactions", nargs="*")
    ap.add_argument("--settings", nargs="*", choices=list(SETTINGS))
    ap.add_argument("--sheets", action="store_true", help="also draw the contact sheets (tools/quality.py)")
    a = ap.parse_args(argv)
    rows = run(Path(a.out), a.walks, a.reactions, a.settings, a.sheets)
    print(summary_counts(rows))
    print(f"{len(rows)} runs; table in {Path(a.out) / 'independent.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
