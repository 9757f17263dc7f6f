"""The whole pain timeline (paper §5 and §9): ``make_it_hurt(walk, reaction, settings)``.

The paper's script, stage by stage (stage names are what scripts and the NLA see):

``approach``      the walk;
``impact``        a blend (§6) from the walk into the reaction clip at the hit, then the
                  reaction (stagger, fall, ...) up to the stationary stretch;
``hand_reach``    meanwhile the hand reaches for the impact point (§7) ...
``hurt_loop``     ... and the character stays in a motion-graph loop over the
                  stationary stretch (§8) while the pain ``P(t) = P0 exp(-t / tau)`` is
                  above ``theta_lower`` (the loop may be seated: nothing assumes standing);
``recovery``      what the reaction clip does after the stretch (getting up), if anything;
``lower_return``  the lower body (root and legs) partial-blends into the walk, which
                  restarts slowly, while the upper body stays hurt and holds the head;
``return``        below ``theta_upper`` the upper body blends into the walk too and the
                  hand lets go (``hand_release``); then the plain walk to the end.
``hand_hold``     spans from the end of the reach to the release.

All of it is numpy on one skeleton: if the two clips' skeletons differ, the walk is
retargeted onto the reaction's (or the other way, ``settings.skeleton``).  Nothing is
mutated.  ``PainResult.report`` holds the quality figures the tests check: the worst
transition pop ratio, bone-length drift, palm-to-target distance on held frames, loop
repetition, and the distance of the final frames from the aligned walk.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import blend as _blend
from . import curves, ik, motiongraph, resample
from .motion import Motion
from .settings import PainSettings

__all__ = ["PainSettings", "PainResult", "make_it_hurt", "pain_curve", "detect_hit", "walking_range"]

BODY_STAGES = ("approach", "impact", "hurt_loop", "recovery", "lower_return", "return")
HAND_STAGES = ("hand_reach", "hand_hold", "hand_release")


@dataclass
class PainResult:
    """What ``make_it_hurt`` returns.

    motion       the whole result (hand IK applied), on one skeleton, at ``settings.fps``
    stages       list of ``(name, first, last)`` result frames, inclusive, in time order
                 (body stages partition the frames; hand stages overlap them)
    report       quality figures and what was chosen automatically (a plain dict)
    base_motion  the same timeline before the hand IK (what the body stages show)
    hand_joints  joints whose rotations the hand IK changes (upper arm, forearm)
    walk_aligned the walk as it plays in the return stages (aligned, slow restart)
    """

    motion: Motion
    stages: list
    report: dict
    base_motion: Motion = None
    hand_joints: tuple = ()
    walk_aligned: Motion = None
    loop_frames: np.ndarray = None
    extras: dict = field(default_factory=dict)

    def stage(self, name: str) -> tuple:
        for s in self.stages:
            if s[0] == name:
                return s
        raise KeyError(f"no stage {name!r}")


def pain_curve(settings: PainSettings, seconds) -> np.ndarray:
    """P(t) = P0 exp(-t / tau), t in seconds after the hit."""
    return settings.pain_strength * np.exp(-np.asarray(seconds, dtype=float) / settings.pain_decay)


def _time_to(settings: PainSettings, theta: float) -> float:
    """Seconds after the hit until P(t) falls to ``theta`` (0 if it starts below)."""
    return max(0.0, settings.pain_decay * float(np.log(settings.pain_strength / theta)))


def _runs(mask: np.ndarray) -> list:
    """(first, last) inclusive index runs where ``mask`` is True."""
    m = np.concatenate(([False], np.asarray(mask, dtype=bool), [False]))
    d = np.diff(m.astype(np.int8))
    starts = np.nonzero(d == 1)[0]
    stops = np.nonzero(d == -1)[0] - 1
    return list(zip(starts.tolist(), stops.tolist()))


def walking_range(walk: Motion) -> tuple:
    """(first, last) frames of the walk clip's longest stretch of moving root."""
    moving = ~motiongraph.stationary_frames(walk)
    runs = _runs(moving)
    if not runs:
        raise ValueError(f"the walk clip {walk.name!r} never moves; give walk_range")
    return max(runs, key=lambda r: r[1] - r[0])


def detect_hit(reaction: Motion, loop_first: int, world=None) -> int:
    """The frame of the hit: where the head drops fastest relative to the pelvis.

    Searched between 6 s and 2 s before the stationary stretch (a hit throws the head
    before the character staggers and comes to rest); the head's height above the
    root-motion joint, smoothed over 0.1 s, falling fastest over 0.2 s marks it.
    """
    from . import roles

    fps = reaction.fps
    p = reaction.world_positions() if world is None else world[0]
    head = roles.detect(reaction.skeleton).index("head", reaction.skeleton)
    if head is None:
        head = len(reaction.skeleton) - 1
    u = reaction.up_index
    rel = p[:, head, u] - p[:, reaction.hips_index(), u]
    k = max(1, int(round(0.1 * fps)))
    rel = np.convolve(np.pad(rel, (k, k), mode="edge"), np.ones(k) / k, mode="same")[k:-k]
    lag = max(1, int(round(0.2 * fps)))
    drop = np.full(len(rel), -np.inf)
    drop[lag:] = rel[:-lag] - rel[lag:]
    lo = max(lag, loop_first - int(round(6.0 * fps)))
    hi = max(lo + 1, loop_first - int(round(2.0 * fps)))
    if hi <= lo or lo >= len(rel):
        return max(0, loop_first - int(round(3.0 * fps)))
    return int(lo + np.argmax(drop[lo:hi]) - lag)


def _to_fps(frame, src_fps, dst_fps) -> int:
    return int(round(frame * dst_fps / src_fps))


def _max_jump(world_pos: np.ndarray) -> float:
    if len(world_pos) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(world_pos, axis=0), axis=-1).max())


def _same_space(walk: Motion, reaction: Motion, settings: PainSettings) -> tuple:
    """Both clips on one skeleton, in one space, at the output frame rate."""
    if walk.up != reaction.up or walk.unit != reaction.unit:
        raise ValueError(f"the clips are in different spaces (walk {walk.up} up, {walk.unit}; reaction "
                         f"{reaction.up} up, {reaction.unit}); convert both (e.g. space.to_blender) first")
    if not walk.skeleton.same_structure(reaction.skeleton):
        from . import retarget

        if settings.skeleton == "reaction":
            walk = retarget.retarget(walk, reaction.skeleton)
        else:
            reaction = retarget.retarget(reaction, walk.skeleton)
    fps = settings.fps or reaction.fps
    return resample.resample(walk, fps), resample.resample(reaction, fps), fps


def _time_warp(motion: Motion, start: int, num_frames: int, ramp_frames: int, curve: str) -> Motion:
    """``num_frames`` frames of ``motion`` from ``start`` whose playback speed ramps
    from 0 to 1 over ``ramp_frames`` (the walk "starts slowly"), then plays on; the
    clip's last frame holds once it runs out."""
    if ramp_frames > 1:
        speed = np.ones(num_frames)
        speed[:ramp_frames] = curves.ratio(curve, ramp_frames)
    else:
        speed = np.ones(num_frames)
    pos = start + np.concatenate(([0.0], np.cumsum(speed[:-1])))
    return resample.sample(motion, pos)


def make_it_hurt(walk: Motion, reaction: Motion, settings: PainSettings = None) -> PainResult:
    """The whole pain timeline from a walk and an impact/recovery clip (see module doc).

    ``walk`` and ``reaction`` must be in the same space (up axis and unit); their
    skeletons may differ (one is retargeted).  Frame ranges in ``settings`` index each
    clip at its own frame rate.  Returns a :class:`PainResult`.  Inputs are not mutated.
    """
    t_start = time.perf_counter()
    s = (settings or PainSettings()).validate()
    src_walk_fps, src_reac_fps = walk.fps, reaction.fps
    W, R, fps = _same_space(walk, reaction, s)
    rep = {"fps": fps, "settings": s.to_dict(), "seconds": {}}
    sec = lambda x: int(round(x * fps))  # noqa: E731

    # -- ranges ---------------------------------------------------------------------------
    R_world = R.forward_kinematics()
    if s.reaction_range is not None:
        r_first, r_last = (_to_fps(f, src_reac_fps, fps) for f in s.reaction_range)
        r_last = min(r_last, R.num_frames - 1)
    else:
        r_first, r_last = None, R.num_frames - 1
    if s.loop_range is not None:
        l_first, l_last = (_to_fps(f, src_reac_fps, fps) for f in s.loop_range)
    else:
        search = (r_first + sec(1.0) if r_first is not None else None, r_last + 1)
        l_first, l_last = motiongraph.longest_stationary_stretch(R, search=search, world=R_world)
    if r_first is None:
        r_first = detect_hit(R, l_first, R_world)
    if not (0 <= r_first < l_first < l_last <= r_last < R.num_frames):
        raise ValueError(f"reaction frames must satisfy hit < loop start < loop end <= last frame, got hit {r_first}, "
                         f"loop {l_first}-{l_last}, last {r_last} (at {fps:g} fps)")
    if s.walk_range is not None:
        w_first, w_last = (_to_fps(f, src_walk_fps, fps) for f in s.walk_range)
    else:
        w_first, w_last = walking_range(W)
    w_last = min(w_last, W.num_frames - 1)
    rep.update(reaction_range=[r_first, r_last], loop_range=[l_first, l_last], walk_range=[w_first, w_last])

    # -- approach + impact (§6): walk, blend into the reaction at the hit ----------------------
    n_app = max(1, sec(s.approach_seconds))
    t_b = max(1, sec(s.blend_seconds))
    if w_first + n_app + t_b > W.num_frames:
        raise ValueError("the walk clip is too short for the approach and the blend")
    walk_part = W.frames(w_first, w_first + n_app + t_b)
    impact_full = _blend.blend(walk_part, n_app, R, r_first, t_b, curve=s.blend_curve, align=s.align)
    # The aligned reaction is what the loop and the recovery continue.
    R_al = _blend.align(R, r_first, walk_part, n_app, s.align)
    n_impact = l_first - r_first
    head_part = impact_full.frames(0, n_app + n_impact)

    # -- hurt loop (§8) while P > theta_lower --------------------------------------------------
    t_lower = _time_to(s, s.theta_lower)
    t_upper = _time_to(s, s.theta_upper)
    if s.stationary_seconds is not None:
        n_loop = max(2, sec(s.stationary_seconds))
    else:
        n_loop = max(sec(1.0), sec(t_lower) - n_impact)
    t0 = time.perf_counter()
    loop, loop_rep = motiongraph.synthesize_loop(
        R_al, n_loop, first=l_first, last=l_last, seed=s.seed, delta=s.loop_delta, d_threshold=s.loop_threshold,
        blend_frames=s.loop_blend_frames, end_frame=l_last)
    rep["seconds"]["hurt_loop"] = time.perf_counter() - t0

    # -- recovery: the rest of the reaction clip, blended in from the loop's end ---------------
    hurt = _concat([head_part, loop])
    k = min(max(1, s.loop_blend_frames), n_loop, max(1, l_last + 1 - l_first))
    if r_last > l_last:
        a = hurt.num_frames - k
        b = l_last + 1 - k
        joined = _blend.blend(hurt, a, R_al.frames(0, r_last + 1), b, k, curve="ease_in_out", align="ground")
        hurt = joined
    n_recovery = hurt.num_frames - (n_app + n_impact + n_loop)
    e = hurt.num_frames  # first frame after the hurt part

    # -- the return (§9): lower body first, then the upper body --------------------------------
    elapsed = (e - n_app) / fps                       # seconds since the hit at the lower return
    n_lower = max(sec(s.min_lower_return_seconds), sec(t_upper - elapsed))
    n_ret = max(1, sec(s.return_seconds))
    ramp = max(1, sec(s.walk_restart_seconds))
    walk_frames_left = W.num_frames - w_first
    n_tail = n_lower + n_ret + max(sec(0.5), 1)
    n_tail = max(n_tail, min(walk_frames_left, n_lower + n_ret + sec(3.0)))
    W_warp = _time_warp(W, w_first, n_tail, ramp, s.blend_curve)
    last_pose = hurt.frames(e - 1, e)
    W_al = _blend.align(W_warp, 0, last_pose, 0, s.align)
    hold = last_pose.take(np.zeros(n_tail, dtype=np.int64))
    J = len(R.skeleton)
    regions = _blend.region_weights(R.skeleton, "lower")
    lower = np.asarray(regions, dtype=float)
    upper = 1.0 - lower
    w = np.zeros((n_tail, J))
    r_low = curves.ratio(s.blend_curve, n_ret)
    ramp_low = np.ones(n_tail)
    ramp_low[:n_ret] = r_low
    ramp_up = np.zeros(n_tail)
    ramp_up[n_lower:n_lower + n_ret] = r_low[: max(0, min(n_ret, n_tail - n_lower))]
    ramp_up[n_lower + n_ret:] = 1.0
    w = ramp_low[:, None] * lower[None] + ramp_up[:, None] * upper[None]
    tail = _blend.blend_postures(hold, W_al, w, root_joint=R.hips_index())
    base = _concat([hurt, tail])
    F = base.num_frames

    stages = [("approach", 0, n_app - 1), ("impact", n_app, n_app + n_impact - 1),
              ("hurt_loop", n_app + n_impact, n_app + n_impact + n_loop - 1)]
    cur = n_app + n_impact + n_loop
    if n_recovery > 0:
        stages.append(("recovery", cur, cur + n_recovery - 1))
    cur = e
    stages.append(("lower_return", cur, cur + n_lower - 1))
    stages.append(("return", cur + n_lower, F - 1))

    # -- the hand (§7): reach after the hit, hold, release when the upper body returns --------
    reach_start = n_app + sec(s.hand_delay_seconds)
    t_hand = max(1, sec(s.hand_seconds))
    release_at = e + n_lower
    reach_start = min(reach_start, release_at - t_hand)
    profile = ik.reach_profile(F, reach_start, t_hand, hold_until=release_at, t_release=t_hand,
                               curve=s.hand_curve)
    t0 = time.perf_counter()
    point = None if s.impact_point is None else np.asarray(s.impact_point, dtype=float)
    reach = ik.hand_to_impact(base, profile, bone=s.impact_bone, local_point=point, hand=s.hand,
                              arc="auto" if s.arc is None else tuple(s.arc))
    rep["seconds"]["hand"] = time.perf_counter() - t0
    final = reach.motion
    changed = np.nonzero(np.any(np.abs(final.rotations - base.rotations) > 0, axis=(0, 2)))[0]
    hand_joints = tuple(int(j) for j in changed)
    stages.append(("hand_reach", profile.reach[0], profile.reach[1] - 1))
    stages.append(("hand_hold", profile.hold[0], profile.hold[1] - 1))
    stages.append(("hand_release", profile.release[0], profile.release[1] - 1))
    stages.sort(key=lambda st: (st[1], BODY_STAGES.index(st[0]) if st[0] in BODY_STAGES else 9))

    # -- quality figures ---------------------------------------------------------------------
    t0 = time.perf_counter()
    world = final.forward_kinematics()
    rep.update(_quality(final, world, W, R, stages, loop_rep, reach, W_al, tail, e, n_lower + n_ret, s, fps,
                        walk_first=w_first, hit=r_first))
    rep["hand"] = reach.side
    rep["hand_joints"] = [final.skeleton.names[j] for j in hand_joints]
    rep["stages"] = [list(st) for st in stages]
    rep["frames"] = F
    rep["pain"] = {"t_lower": t_lower, "t_upper": t_upper, "P0": s.pain_strength, "tau": s.pain_decay}
    rep["seconds"]["quality"] = time.perf_counter() - t0
    rep["seconds"]["total"] = time.perf_counter() - t_start
    final = final.replace(name="pain")
    return PainResult(final, stages, rep, base_motion=base, hand_joints=hand_joints, walk_aligned=W_al,
                      loop_frames=loop_rep.frames, extras={"loop_report": loop_rep, "reach": reach})


def _concat(parts) -> Motion:
    parts = [p for p in parts if p.num_frames]
    t = np.concatenate([p.translations for p in parts])
    q = np.concatenate([p.rotations for p in parts])
    return parts[0].replace(skeleton=parts[0].skeleton, translations=t, rotations=q)


def _quality(final, world, W, R, stages, loop_rep, reach, W_al, tail, e, n_return, s, fps, *, walk_first, hit):
    """The figures of issue 4 item 7, measured on the result."""
    pos = world[0]
    out = {}
    # Bone lengths equal the rest lengths on every frame.
    sk = final.skeleton
    par = sk.parents
    child = np.nonzero(par >= 0)[0]
    lengths = np.linalg.norm(pos[:, child] - pos[:, par[child]], axis=-1)
    rest = np.linalg.norm(final.translations[:, child], axis=-1)
    out["bone_length_error"] = float(np.abs(lengths - rest).max()) if len(child) else 0.0
    # Pops: at every stage boundary, the largest joint jump in a window around it versus the
    # largest in the source clips around the corresponding frames.
    wpos = W.world_positions()
    rpos = R.world_positions()
    ref = max(_max_jump(wpos[walk_first:]), _max_jump(rpos[hit:]))
    win = max(2, int(round(0.3 * fps)))
    transitions = []
    for name, first, last in stages:
        if name in ("approach",) or name.startswith("hand"):
            continue
        lo, hi = max(0, first - win), min(len(pos), first + win)
        transitions.append({"stage": name, "frame": first, "jump": _max_jump(pos[lo:hi])})
    worst = max((t["jump"] for t in transitions), default=0.0)
    out["transitions"] = transitions
    out["source_max_jump"] = ref
    out["worst_pop_ratio"] = worst / ref if ref > 0 else 0.0
    # The palm on the target while held (where reachable).
    held = (reach.weight >= 1.0 - 1e-9) & reach.reachable
    out["palm_error_max"] = float(reach.error[held].max()) if held.any() else 0.0
    out["held_frames"] = int(held.sum())
    out["unreachable_held_frames"] = int(((reach.weight >= 1.0 - 1e-9) & ~reach.reachable).sum())
    # The loop is not a plain repetition: no 1-second window of source frames twice in a row.
    frames = np.asarray(loop_rep.frames)
    W1 = int(round(fps))
    repeats = 0
    for t in range(0, max(0, len(frames) - 2 * W1 + 1)):
        if np.array_equal(frames[t:t + W1], frames[t + W1:t + 2 * W1]):
            repeats += 1
    out["loop_back_to_back_repeats"] = repeats
    out["loop"] = {"nodes": loop_rep.nodes, "edges": loop_rep.edges, "transitions_used": loop_rep.transitions_used,
                   "worst_transition_cost": loop_rep.worst_transition_cost, "frames": int(len(frames)),
                   "reference_frame": loop_rep.reference_frame, "end_distance": loop_rep.end_distance}
    # After the full return, the motion equals the aligned walk.
    done = e + n_return
    if done < len(pos):
        wal = W_al.world_positions()[n_return:]
        out["final_walk_error"] = float(np.abs(pos[done:] - wal[: len(pos) - done]).max())
    else:
        out["final_walk_error"] = 0.0
    return out
