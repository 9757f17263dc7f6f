"""The whole pain timeline (paper §5 and §9): ``make_it_hurt(walk, reaction, settings)``.

The paper's script, stage by stage (stage names are what scripts and the NLA see):

``approach``      the walk;
``impact``        a blend (§6) from the walk into the reaction clip at the hit, then the
                  reaction (stagger, fall, ...) up to the stationary stretch;
``hand_reach``    meanwhile the hand reaches for the impact point (§7) ...
``hurt_loop``     ... and the character stays in a motion-graph loop over the
                  stationary stretch (§8) while the pain is above ``theta_lower`` (the
                  loop may be seated: nothing assumes standing);
``recovery``      the rest of the reaction clip (getting up), from the last frame of
                  the loop's motion graph on; empty when the clip ends there;
``lower_return``  the lower body (root and legs) partial-blends (§6.3) into the walk,
                  which restarts slowly, while the upper body stays hurt and the hand
                  holds the impact point;
``return``        once the pain is below ``theta_upper`` the upper body blends into the
                  walk too and the hand lets go (``hand_release``); then the plain walk.
``hand_hold``     spans from the end of the reach to the release.

The pain schedule (§9, beyond the paper: an exponential decay).  ``P(t) = P0 exp(-t /
tau)`` with ``t`` in seconds from the hit (the first frame of ``impact``, where the
blend into the reaction's hit frame starts).  It falls to a threshold ``theta`` at ``t_theta = tau
ln(P0 / theta)`` (0 if ``P0 <= theta``), and with ``fps`` the output rate and ``A`` the
approach's length in frames:

* ``hurt_loop`` ends on frame ``A + round(t_lower * fps) - 1``, but lasts at least
  ``min_loop_seconds`` (a reaction that takes longer than ``t_lower`` to come to rest
  still rests that long); ``stationary_seconds`` replaces the pain rule for its length;
* ``recovery`` is as long as the clip makes it;
* ``lower_return`` ends on frame ``A + round(t_upper * fps) - 1``, but lasts at least
  ``min_lower_return_seconds``;
* ``return``: the upper body blends over ``return_seconds``, the hand releases (over
  ``hand_seconds`` or more) from the stage's first frame, and ``final_walk_seconds`` of
  plain walk follow the later of the two.

Joins.  Every stage starts from where the previous one left off.  The loop starts on
the reaction frame after the impact stage's last one (its reference posture).  Its
random walk aims at the last frame of its motion graph (the latest posture it can
reach) and ends on a natural run; the recovery then plays the reaction on from the
frame after the graph's last one, joined by one more transition, blended over longer
the farther the two postures are (up to ``JOIN_FACTOR`` times the loop's
``d_threshold``; farther, the reaction plays on from the loop's last frame instead),
and keeps the ground offset the loop carries, so nothing jumps.  The approach walks,
and the walk that the return blends into restarts, from where the walk clip's walking
stretch is steady (:func:`_steady_start`), the restart's playback speed ramping from 0
to 1 over ``walk_restart_seconds`` (the ramp's advance is a whole number of frames, so
that afterwards the walk shows the clip's own frames), aligned (ground plane and
heading) on the last hurt pose.  When the walk clip's walking stretch runs out, it is
looped over a gait cycle found in it (the pair of frames whose postures and velocities
match best, at least ``WALK_CYCLE_SECONDS`` apart), each jump aligned and blended.
The reach and the release take ``hand_seconds``, longer where the arm would otherwise
move faster than the body around it allows (see :func:`quality_figures`), the release
at most as long as the upper body's return.

All of it is numpy on one skeleton: if the two clips' skeletons differ, the walk is
retargeted onto the reaction's (or the other way, ``settings.skeleton``).  Nothing is
mutated.  ``PainResult.report`` holds the quality figures of issue 4 item 7 (see
:func:`quality_figures`) and what was chosen automatically.
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field

import numpy as np

from . import blend as _blend
from . import curves, ik, motiongraph, resample
from .motion import Motion, concat
from .settings import PainSettings

__all__ = ["PainSettings", "PainResult", "make_it_hurt", "pain_curve", "pain_times", "detect_hit",
           "walking_range", "quality_figures", "BODY_STAGES", "HAND_STAGES"]

BODY_STAGES = ("approach", "impact", "hurt_loop", "recovery", "lower_return", "return")
HAND_STAGES = ("hand_reach", "hand_hold", "hand_release")

POP_WINDOW_SECONDS = 0.25   # "around" a transition, in the result and in the sources
POP_LIMIT = 1.5             # worst jump near a transition / worst jump in the sources around it
WALK_CYCLE_SECONDS = 0.8    # shortest gait cycle the walk is looped over
WALK_JUMP_SECONDS = 0.2     # blend at each jump of the looped walk
WALK_SEARCH_SECONDS = 6.0   # the gait cycle is searched in the walking stretch's last seconds
STEADY_SPEED = 0.9          # the walk is used from where its speed reaches this share of its median
REPEAT_WINDOW_SECONDS = 1.0  # no window this long plays twice in a row in the hurt loop
JOIN_FACTOR = 2.0           # the loop may join the recovery across this many d_threshold

# Columns of PainResult.extras["source_frames"].
WALK_A, WALK_B, REACTION_A, REACTION_B = range(4)


@dataclass
class PainResult:
    """What ``make_it_hurt`` returns.

    motion       the whole result (hand IK applied), on one skeleton, at ``settings.fps``
    stages       list of ``(name, first, last)`` result frames, inclusive, in time order
                 (body stages partition the frames; hand stages overlap them)
    report       quality figures and what was chosen automatically (a plain dict)
    base_motion  the same timeline before the hand IK (what the body stages show)
    hand_joints  joints whose rotations the hand IK changes (upper arm, forearm)
    walk_aligned the walk as it plays from the first frame of ``lower_return`` on
                 (aligned, slow restart, looped if needed): result frame
                 ``lower_return.first + i`` shows its frame ``i`` once fully returned
    loop_frames  reaction frame (at the output rate) of every hurt-loop frame
    extras       ``source_frames`` ``(F, 4)``: for every result frame, the walk and
                 reaction frames (at the output rate, on the result skeleton; columns
                 ``WALK_A, WALK_B, REACTION_A, REACTION_B``, NaN where unused) it is
                 made from (two of one clip inside a jump's blend); ``walk`` and
                 ``reaction``: both clips as prepared (same skeleton, output rate,
                 unaligned); ``loop_report``; ``reach`` (the :class:`ik.HandReach`);
                 ``hit_frame`` etc. are in ``report``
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
        """``(name, first, last)`` of the stage called ``name`` (KeyError if absent)."""
        for s in self.stages:
            if s[0] == name:
                return s
        raise KeyError(f"no stage {name!r}")


# -- the pain schedule (§9) -----------------------------------------------------------------

def pain_curve(settings: PainSettings, seconds) -> np.ndarray:
    """P(t) = P0 exp(-t / tau), ``t`` in seconds after the hit.  Does not mutate its inputs."""
    return settings.pain_strength * np.exp(-np.asarray(seconds, dtype=float) / settings.pain_decay)


def _time_to(settings: PainSettings, theta: float) -> float:
    """Seconds after the hit until P(t) falls to ``theta`` (0 if it starts below)."""
    return max(0.0, settings.pain_decay * float(np.log(settings.pain_strength / theta)))


def pain_times(settings: PainSettings) -> tuple:
    """``(t_lower, t_upper)``: seconds after the hit until P(t) reaches each threshold."""
    return _time_to(settings, settings.theta_lower), _time_to(settings, settings.theta_upper)


# -- choosing the clips' parts ----------------------------------------------------------------------

def walking_range(walk: Motion) -> tuple:
    """(first, last) frames of the walk clip's longest stretch of moving root.

    Raises ValueError when the root never moves.  Does not mutate ``walk``.
    """
    moving = ~motiongraph.stationary_frames(walk)
    starts, stops = motiongraph.runs(moving)
    runs = list(zip(starts.tolist(), (stops - 1).tolist()))
    if not runs:
        raise ValueError(f"the walk clip {walk.name!r} never moves; give walk_range")
    first, last = max(runs, key=lambda r: r[1] - r[0])
    return int(first), int(last)


def detect_hit(reaction: Motion, loop_first: int, world=None) -> int:
    """The frame of the hit: where the head drops fastest relative to the pelvis.

    Searched between 6 s and 2 s before the stationary stretch (a hit throws the head
    before the character staggers and comes to rest); the head's height above the
    root-motion joint, smoothed over 0.1 s, falling fastest over 0.2 s marks it.
    ``world`` may pass ``reaction.forward_kinematics()``.  Does not mutate ``reaction``.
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
    return resample.resample(walk, fps), resample.resample(reaction, fps), float(fps)


def _clip_range(value, name: str, src_fps: float, fps: float, num_frames: int) -> tuple:
    """A settings range (source frames) at the output rate, checked against the clip."""
    first, last = (_to_fps(f, src_fps, fps) for f in value)
    if not 0 <= first < last <= num_frames - 1:
        raise ValueError(f"setting {name!r}: frames {list(value)} are not a range inside the clip "
                         f"(frames 0 .. {int(round((num_frames - 1) * src_fps / fps))} at {src_fps:g} fps)")
    return first, last


# -- the walk: looped over a gait cycle when it runs out, restarted slowly ----------------------------

def _walk_cycle(W: Motion, first: int, last: int) -> tuple:
    """``(a, b)``: the walk may jump from frame ``b`` to ``a + 1`` (``a < b`` in
    ``first .. last``), the pair whose root-relative, heading-free postures over three
    frames (so velocities too) and root ground speeds match best, ``b - a`` at least a
    gait cycle.  None when the stretch is too short."""
    fps = W.fps
    gap = max(2, int(round(WALK_CYCLE_SECONDS * fps)))
    # Late in the stretch the walk is steady; a bounded search also keeps D small.
    first = max(first, last - int(round(WALK_SEARCH_SECONDS * fps)))
    if last - first < gap + 2:
        return None
    P = motiongraph.root_relative_positions(W, remove_heading=True)[first:last + 1]
    root = W.root_positions()[first:last + 1][:, list(W.ground_axes)]
    speed = np.linalg.norm(np.gradient(root, axis=0), axis=-1)
    n = len(P)
    J = P.shape[1]
    D = np.zeros((n, n))
    for j in range(J):
        d = np.linalg.norm(P[:, None, j] - P[None, :, j], axis=-1)
        D[1:-1, 1:-1] += d[:-2, :-2] + d[1:-1, 1:-1] + d[2:, 2:]
    D += 3.0 * J * np.abs(speed[:, None] - speed[None, :])
    i, k = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    bad = (k - i < gap) | (i < 1) | (k > n - 2)
    D[bad] = np.inf
    a, b = np.unravel_index(int(np.argmin(D)), D.shape)
    if not np.isfinite(D[a, b]):
        return None
    return first + int(a), first + int(b)


def _steady_start(W: Motion, first: int, last: int) -> int:
    """The first frame of ``first .. last`` where the walk's root ground speed (over
    0.5 s) reaches ``STEADY_SPEED`` of the stretch's median: walks start from rest,
    or (the CMU one) rise from a dip first, and neither is the walk to approach with
    or to restart (the restart's own slowness comes from the speed ramp)."""
    speed = motiongraph.ground_speed(W, 0.5)[first:last + 1]
    if len(speed) == 0:
        return first
    return first + int(np.argmax(speed >= STEADY_SPEED * np.median(speed)))


def _walk_source(W: Motion, first: int, last: int, num_frames: int, curve: str, cycle) -> tuple:
    """``num_frames`` frames of the walk from ``first``: ``(Motion, sources (n, 2))``.

    Plays the clip while its walking stretch (up to ``last``) lasts, then loops the
    gait cycle ``cycle = (a, b)``: at each jump from ``b`` to ``a + 1`` the looped part is
    aligned (ground plane and heading) on the outgoing frames and blended in over
    ``WALK_JUMP_SECONDS``.  Without a cycle the clip plays on (and holds its last frame).
    ``sources[:, 0]`` is the walk frame shown, ``sources[:, 1]`` the incoming one inside
    a jump's blend (NaN elsewhere).
    """
    num_frames = int(num_frames)
    if cycle is None or first + num_frames - 1 <= last:
        idx = np.minimum(np.arange(first, first + num_frames), W.num_frames - 1)
        src = np.full((num_frames, 2), np.nan)
        src[:, 0] = idx
        return W.take(idx), src
    a, b = cycle
    k = max(2, min(int(round(WALK_JUMP_SECONDS * W.fps)), b - a))
    body = W.frames(0, b + 1)
    pieces = [W.frames(first, b + 1)]
    srcs = [np.column_stack((np.arange(first, b + 1), np.full(b + 1 - first, np.nan)))]
    total = b + 1 - first
    while total < num_frames:
        last_piece = pieces[-1]
        # The blend needs the outgoing frames only: the last k of what plays so far.
        tail = last_piece.frames(last_piece.num_frames - k - 1)
        joined = _blend.blend(tail, 1, body, a + 1 - k, k, curve=curve, align="ground")
        pieces[-1] = last_piece.frames(0, last_piece.num_frames - k - 1)
        prev = srcs[-1]
        srcs[-1] = prev[:len(prev) - k - 1]
        pieces.append(joined)
        incoming = np.concatenate(([np.nan], np.arange(a + 1 - k, a + 1)))
        blended = np.column_stack((prev[len(prev) - k - 1:, 0], incoming))
        srcs.append(np.concatenate((blended, np.column_stack((np.arange(a + 1, b + 1), np.full(b - a, np.nan))))))
        total += b - a
    motion = concat(pieces)
    src = np.concatenate(srcs)
    return motion.frames(0, num_frames), src[:num_frames]


def _restart_times(num_frames: int, ramp: int, curve: str) -> np.ndarray:
    """Walk frame positions for a playback speed ramping from 0 to 1 over ``ramp``
    frames.  The ramp's advance is rounded to whole frames, so that from the end of the
    ramp on every position is a whole frame (the clip's own frames, not slerped ones)."""
    speed = np.ones(num_frames)
    if ramp > 1:
        r = curves.ratio(curve, ramp)
        total = float(r[:-1].sum())
        speed[:ramp] = r * (max(1.0, round(total)) / total) if total > 0 else r
        speed[ramp - 1] = 1.0
    pos = np.concatenate(([0.0], np.cumsum(speed[:-1])))
    if ramp > 1:
        pos[ramp:] = np.round(pos[ramp - 1]) + np.arange(1, num_frames - ramp + 1)
    return pos


# -- small helpers ----------------------------------------------------------------------------------

def _loop_blend(s: PainSettings, fps: float) -> int:
    """Frames of each motion-graph transition's blend (settings.loop_blend_*)."""
    return max(1, int(s.loop_blend_frames), int(round(s.loop_blend_seconds * fps)))


def _impact_joint(skeleton, bone: str) -> int:
    if bone in skeleton.names:
        return skeleton.index(bone)
    try:
        j = _blend.role_index(skeleton, bone)
    except ValueError:
        j = None
    if j is None:
        raise ValueError(f"setting 'impact_bone': {bone!r} is neither a joint name nor a bone role found on "
                         f"this skeleton ({', '.join(skeleton.names[:6])}, ...)")
    return j


def _loop_exit(R_al: Motion, first: int, last: int, s: PainSettings) -> tuple:
    """``(exit, prepared)``: the last source frame of the loop's motion graph (the latest
    posture the loop can reach, so the recovery replays as little of the stationary
    stretch as the graph allows) and the :class:`motiongraph.LoopGraph` itself (its
    root-relative positions of every frame and transition threshold), for the loop."""
    try:
        prepared = motiongraph.loop_graph(R_al, first, last, s.loop_delta, s.loop_threshold)
    except ValueError as exc:
        raise ValueError(f"setting 'loop_range': frames {first}..{last} (at {R_al.fps:g} fps) cannot be "
                         f"looped: {exc}") from None
    return int(prepared.graph.frames[-1]), prepared


# -- the timeline ---------------------------------------------------------------------------------------

def make_it_hurt(walk: Motion, reaction: Motion, settings: PainSettings = None) -> PainResult:
    """The whole pain timeline from a walk and an impact/recovery clip (see module doc).

    ``walk`` and ``reaction`` must be in the same space (up axis and unit); their
    skeletons may differ (one is retargeted).  Frame ranges in ``settings`` index each
    clip at its own frame rate.  Returns a :class:`PainResult`.  Raises ValueError
    naming the setting when one is bad or does not fit the clips.  Inputs are not
    mutated.
    """
    t_start = time.perf_counter()
    s = (settings or PainSettings()).validate()
    secs = {}
    W, R, fps = _same_space(walk, reaction, s)
    secs["prepare"] = time.perf_counter() - t_start
    rep = {"fps": fps, "settings": s.to_dict(), "seconds": secs}

    def sec(x):
        return int(round(x * fps))

    # -- ranges ---------------------------------------------------------------------------
    t0 = time.perf_counter()
    R_world = R.forward_kinematics()
    if s.reaction_range is not None:
        r_first, r_last = _clip_range(s.reaction_range, "reaction_range", reaction.fps, fps, R.num_frames)
    else:
        r_first, r_last = None, R.num_frames - 1
    if s.loop_range is not None:
        l_first, l_last = _clip_range(s.loop_range, "loop_range", reaction.fps, fps, R.num_frames)
    else:
        search = (r_first + sec(1.0) if r_first is not None else None, r_last + 1)
        l_first, l_last = motiongraph.longest_stationary_stretch(R, search=search, world=R_world)
    if r_first is None:
        r_first = detect_hit(R, l_first, R_world)
    if not (r_first < l_first and l_last <= r_last):
        name = "loop_range" if s.loop_range is not None else "reaction_range"
        raise ValueError(f"setting {name!r}: the loop range must lie after the hit and inside the reaction "
                         f"range (hit {r_first}, loop {l_first}-{l_last}, last {r_last}, frames at {fps:g} fps)")
    # The loop starts on its reference posture, the first stationary frame of the range.
    still = motiongraph.stationary_frames(R, world=R_world)[l_first:l_last + 1]
    if not still.any():
        raise ValueError(f"setting 'loop_range': no stationary frame in {l_first}..{l_last} (at {fps:g} fps)")
    ref = l_first + int(np.argmax(still))
    if s.walk_range is not None:
        w_first, w_last = _clip_range(s.walk_range, "walk_range", walk.fps, fps, W.num_frames)
        w_start = w_first
    else:
        w_first, w_last = walking_range(W)
        w_start = _steady_start(W, w_first, w_last)
    cycle = _walk_cycle(W, w_first, w_last)
    if cycle is not None and w_start > cycle[1] - max(2, int(round(WALK_CYCLE_SECONDS * fps))):
        w_start = w_first  # a walk that only gets steady at its very end: use it all
    rep.update(reaction_range=[r_first, r_last], loop_range=[l_first, l_last], walk_range=[w_first, w_last],
               walk_start=w_start,
               hit_frame=r_first, hit_seconds=r_first / fps, hit_source_frame=_to_fps(r_first, fps, reaction.fps),
               loop_reference_frame=ref, walk_cycle=None if cycle is None else list(cycle))
    secs["ranges"] = time.perf_counter() - t0

    # -- approach + impact (§6): walk, blend into the reaction at the hit ----------------------
    t0 = time.perf_counter()
    n_app = max(1, sec(s.approach_seconds))
    t_b = max(1, sec(s.blend_seconds))
    walk_in, walk_in_src = _walk_source(W, w_start, w_last, n_app + t_b, s.blend_curve, cycle)
    impact_full = _blend.blend(walk_in, n_app, R, r_first, t_b, curve=s.blend_curve, align=s.align)
    # The aligned reaction is what the impact, the loop and the recovery show.
    R_al = _blend.align(R, r_first, walk_in, n_app, s.align)
    n_impact = ref - r_first
    if n_impact < t_b:
        raise ValueError(f"setting 'loop_range': the loop starts {n_impact} frames after the hit, within the "
                         f"{t_b}-frame blend into the reaction (blend_seconds)")
    head_part = impact_full.frames(0, n_app + n_impact)
    src_head = np.full((n_app + n_impact, 4), np.nan)
    n_w = min(n_app + t_b, n_app + n_impact)
    src_head[:n_w, WALK_A] = walk_in_src[:n_w, 0]
    src_head[:n_w, WALK_B] = walk_in_src[:n_w, 1]
    src_head[n_app:, REACTION_A] = np.arange(r_first, ref)
    secs["impact"] = time.perf_counter() - t0

    # -- hurt loop (§8) while P > theta_lower --------------------------------------------------
    t_lower, t_upper = pain_times(s)
    f_lower = n_app + sec(t_lower)      # first frame with P <= theta_lower
    f_upper = n_app + sec(t_upper)      # first frame with P <= theta_upper
    if s.stationary_seconds is not None:
        n_loop = max(1, sec(s.stationary_seconds))
    else:
        n_loop = max(max(1, sec(s.min_loop_seconds)), f_lower - (n_app + n_impact))
    t0 = time.perf_counter()
    exit_frame, prepared = _loop_exit(R_al, l_first, l_last, s)
    positions, d_threshold = prepared.positions, prepared.graph.d_threshold
    loop, loop_rep = motiongraph.synthesize_loop(
        R_al, n_loop, first=l_first, last=l_last, seed=s.seed, delta=s.loop_delta, d_threshold=s.loop_threshold,
        blend_frames=_loop_blend(s, fps), end_frame=exit_frame, prepared=prepared)
    loop_src = np.asarray(loop_rep.frames, dtype=np.int64)
    if loop_src[0] != ref:
        raise RuntimeError(f"the hurt loop starts on frame {loop_src[0]}, not on its reference {ref}")
    secs["hurt_loop"] = time.perf_counter() - t0

    # -- recovery: the rest of the reaction, on from the latest posture the loop reaches --------
    # The loop's walk ends near the graph's exit, not always on it.  Where the postures
    # are close enough (JOIN_FACTOR times the loop's d_threshold), one more transition,
    # blended over longer the farther they are, takes it to the frame after the exit, so
    # the recovery starts there whatever the loop's length; else the reaction plays on
    # from the loop's last frame.  The loop's ground offset (the root carried across
    # its jumps) stays on, so the recovery goes on from where the loop stopped.
    t0 = time.perf_counter()
    hip = R.hips_index()
    g_axes = list(R.ground_axes)
    s_end = int(loop_src[-1])
    b = loop_rep.blend_frames
    settle = max(1, int(round(motiongraph.ROOT_SETTLE_SECONDS * fps)))
    gap = float(motiongraph.posture_distance(positions[s_end], positions[exit_frame]))
    jump = s_end != exit_frame and exit_frame < r_last and gap < JOIN_FACTOR * d_threshold
    if jump:
        k = int(min(JOIN_FACTOR * b, max(b, np.ceil(b * gap / d_threshold))))
        k = min(k, r_last - exit_frame)
        rec_src = np.arange(exit_frame + 1, r_last + 1)
        rec = motiongraph.blend_transitions(R_al, np.concatenate(([s_end], rec_src)), k,
                                            root_settle_frames=settle).frames(1)
    else:
        k = 0
        rec_src = np.arange(s_end + 1, r_last + 1)
        rec = R_al.frames(s_end + 1, r_last + 1)
    n_recovery = len(rec_src)
    parts = [head_part, loop]
    src_core = np.full((n_loop + n_recovery, 4), np.nan)
    src_core[:, REACTION_A] = np.concatenate((loop_src, rec_src))
    for j in np.nonzero(loop_src[1:] != loop_src[:-1] + 1)[0] + 1:
        # Inside a transition's blend the pose mixes the old run's continuation in.
        m = np.arange(j, min(j + b, n_loop))
        src_core[m, REACTION_B] = loop_src[j - 1] + 1 + (m - j)
    if n_recovery:
        if k:
            src_core[n_loop:n_loop + k, REACTION_B] = s_end + 1 + np.arange(k)
        offset = np.zeros(3)
        end_pos = loop.frames(n_loop - 1).world_positions()[0, hip]
        offset[g_axes] = (end_pos - R_al.frames(s_end, s_end + 1).world_positions()[0, hip])[g_axes]
        parts.append(_blend.transform_root(rec, _blend.Alignment(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3),
                                                                  offset)))
    hurt = concat(parts)
    src_parts = [src_head, src_core]
    all_src = src_core[:, REACTION_A].astype(np.int64)
    e = hurt.num_frames  # first frame of lower_return
    secs["recovery"] = time.perf_counter() - t0

    # -- the return (§9): lower body first, then the upper body --------------------------------
    t0 = time.perf_counter()
    n_lower = max(max(1, sec(s.min_lower_return_seconds)), f_upper - e)
    n_up = max(1, sec(s.return_seconds))
    t_hand = max(1, sec(s.hand_seconds))
    n_full = max(n_up, t_hand)          # the upper body is back and the hand released
    n_final = max(1, sec(s.final_walk_seconds))
    n_tail = n_lower + n_full + n_final
    ramp = max(1, sec(s.walk_restart_seconds))
    times = _restart_times(n_tail, ramp, s.blend_curve)
    need = int(np.ceil(times[-1])) + 2
    walk_out, walk_out_src = _walk_source(W, w_start, w_last, need, s.blend_curve, cycle)
    W_warp = resample.sample(walk_out, times)
    last_pose = hurt.frames(e - 1, e)
    W_al = _blend.align(W_warp, 0, last_pose, 0, s.align)
    hold = last_pose.take(np.zeros(n_tail, dtype=np.int64))
    lower = np.asarray(_blend.region_weights(R.skeleton, "lower"), dtype=float)
    upper = 1.0 - lower
    r_ret = curves.ratio(s.blend_curve, n_up)
    ramp_low = np.ones(n_tail)
    ramp_low[:min(n_up, n_tail)] = r_ret[:n_tail]
    ramp_up = np.zeros(n_tail)
    ramp_up[n_lower:n_lower + n_up] = r_ret
    ramp_up[n_lower + n_up:] = 1.0
    weights = ramp_low[:, None] * lower[None] + ramp_up[:, None] * upper[None]
    tail = _blend.blend_postures(hold, W_al, weights, root_joint=hip)
    src_tail = np.full((n_tail, 4), np.nan)
    near = np.clip(np.round(times).astype(np.int64), 0, len(walk_out_src) - 1)
    src_tail[:, WALK_A] = walk_out_src[near, 0]
    src_tail[:, WALK_B] = walk_out_src[near, 1]
    still_held = np.nonzero(weights.min(axis=1) < 1.0)[0]
    src_tail[still_held, REACTION_A] = float(all_src[-1])
    base = concat([hurt, tail])
    sources = np.concatenate(src_parts + [src_tail])
    F = base.num_frames
    secs["return"] = time.perf_counter() - t0

    cur = n_app + n_impact
    stages = [("approach", 0, n_app - 1), ("impact", n_app, cur - 1), ("hurt_loop", cur, cur + n_loop - 1)]
    cur += n_loop
    stages.append(("recovery", cur, cur + n_recovery - 1))
    stages.append(("lower_return", e, e + n_lower - 1))
    stages.append(("return", e + n_lower, F - 1))

    # -- the hand (§7): reach after the hit, hold, release when the upper body returns --------
    t0 = time.perf_counter()
    release_at = e + n_lower
    reach_start = max(0, min(n_app + sec(s.hand_delay_seconds), release_at - t_hand))
    pop_table = _Pops(W, R, sources, s, fps)
    loop_first = n_app + n_impact

    def hand_windows(profile):
        """For the reach and the release: ``(lo, hi, transitions)``, the transitions whose
        windows meet them and the frames those windows cover."""
        st = [x for x in stages if x[0] in BODY_STAGES] + [
            ("hand_reach", profile.reach[0], profile.reach[1] - 1), ("hand_hold", profile.hold[0], profile.hold[1] - 1),
            ("hand_release", profile.release[0], profile.release[1] - 1)]
        out = []
        rows = pop_table.windows(F, transition_list(st, loop_src, loop_first, sources, s, fps))
        for first, stop in (profile.reach, profile.release):
            mine = [row for row in rows if row[3] < stop and row[4] >= first]
            if not mine:
                out.append((first, first, []))
                continue
            out.append((min(r[3] for r in mine), max(r[4] for r in mine) + 1, mine))
        return out

    # A release may grow to the upper body's return (n_full), not into the final walk.
    reach, hand_info = _hand(base, s, reach_start, t_hand, release_at, t_hand, n_full, hand_windows, pop_table)
    profile = hand_info["profile"]
    final = reach.motion
    secs["hand"] = time.perf_counter() - t0
    changed = np.nonzero(np.any(np.abs(final.rotations - base.rotations) > 0, axis=(0, 2)))[0]
    hand_joints = tuple(int(j) for j in changed)
    stages.append(("hand_reach", profile.reach[0], profile.reach[1] - 1))
    stages.append(("hand_hold", profile.hold[0], profile.hold[1] - 1))
    stages.append(("hand_release", profile.release[0], profile.release[1] - 1))
    order = BODY_STAGES + HAND_STAGES
    stages.sort(key=lambda st: (st[1], order.index(st[0])))

    # -- quality figures ---------------------------------------------------------------------
    t0 = time.perf_counter()
    final = final.replace(name="pain")
    done = release_at + max(n_up, profile.release[1] - profile.release[0])
    rep.update(quality_figures(final, stages, sources, W, R, s, fps, loop_frames=loop_src,
                               walk_aligned=W_al, full_return=done, reach=reach, hand_info=hand_info,
                               pop_table=pop_table))
    rep["hand"] = reach.side
    rep["hand_joints"] = [final.skeleton.names[j] for j in hand_joints]
    rep["hand_options"] = hand_info["options"]
    rep["impact_bone"] = final.skeleton.names[hand_info["bone"]]
    rep["impact_point"] = hand_info["point"].tolist()
    rep["palm_point"] = hand_info["contact"].tolist()
    rep["stages"] = [list(st) for st in stages]
    rep["stage_seconds"] = {st[0]: (st[2] - st[1] + 1) / fps for st in stages}
    rep["frames"] = F
    rep["full_return_frame"] = int(done)
    rep["pain"] = {"P0": s.pain_strength, "tau": s.pain_decay, "theta_lower": s.theta_lower,
                   "theta_upper": s.theta_upper, "t_lower": t_lower, "t_upper": t_upper,
                   "hit_result_frame": n_app, "lower_frame": int(f_lower), "upper_frame": int(f_upper)}
    rep["loop"] = {"nodes": loop_rep.nodes, "edges": loop_rep.edges, "transitions_used": loop_rep.transitions_used,
                   "worst_transition_cost": loop_rep.worst_transition_cost, "d_threshold": loop_rep.d_threshold,
                   "delta": loop_rep.delta, "frames": int(n_loop), "reference_frame": loop_rep.reference_frame,
                   "end_frame": s_end, "exit_frame": exit_frame, "end_distance": loop_rep.end_distance,
                   "recovery_from": int(rec_src[0]) if n_recovery else None, "recovery_join_frames": int(k),
                   "tabu_violations": loop_rep.tabu_violations, "seed": s.seed,
                   "frames_sha1": hashlib.sha1(loop_src.tobytes()).hexdigest()}
    secs["quality"] = time.perf_counter() - t0
    secs["total"] = time.perf_counter() - t_start
    return PainResult(final, stages, rep, base_motion=base, hand_joints=hand_joints, walk_aligned=W_al,
                      loop_frames=loop_src, extras={"source_frames": sources, "walk": W, "reaction": R,
                                                    "loop_report": loop_rep, "reach": reach})


# -- the hand ---------------------------------------------------------------------------------------

# (swivel, path) options of ik.reach_hand, tried in turn: ik's default carries the source
# elbow's swivel to the goal on a path about the shoulder, which suits a hanging arm; from
# a raised (guarding) arm that path can swing the elbow round in a frame, which the
# paper's straight path does not; the source elbow as the pole comes last, since its
# plane turns over whenever the goal crosses the upper arm's line, mid-hold too.
HAND_OPTIONS = (("carry", "polar"), ("carry", "linear"), ("pole", "linear"), ("pole", "polar"))
HAND_POP_LIMIT = 1.25   # pop ratio the reach and the release aim at (POP_LIMIT with a margin)
ARM_STEP_LIMIT = 1.5    # the arm's step over the body's nearby steps, anywhere from reach to release
HAND_MAX_SECONDS = 1.5  # a reach or release is lengthened to at most this (or 3 t_hand)


def _hand(base: Motion, s: PainSettings, reach_start: int, t_reach: int, release_at: int, t_release: int,
          max_release: int, windows_fn, pop_table) -> tuple:
    """The palm to the impact point: ``(HandReach, info)``.

    ``windows_fn(profile)`` gives, for the reach and the release, the frames and the
    transitions around them (:func:`quality_figures`); ``pop_table`` measures them.
    ``HAND_OPTIONS`` are solved in turn on those frames alone (cheap) and, where the
    reach or the release pops (above ``HAND_POP_LIMIT``), that part is lengthened in
    proportion to the excess: the paper's ``t_hand`` is the shortest they take (a palm
    travelling half a metre to the back of the head in 0.5 s outruns a slow reaction),
    the release at most ``max_release`` frames; the first option that does not pop
    ends the search.  Of those tried (no pop first), the first whose arm, solved on
    the whole motion, never
    steps more than ``ARM_STEP_LIMIT`` times the body's nearby steps from the reach to
    the release (a pole swivel can swing the elbow round mid-hold) is kept, else the
    one that swings least.  ``info`` holds the options, the profile, the struck bone,
    the impact point and the palm contact.
    """
    sk = base.skeleton
    F = base.num_frames
    rolemap = _blend._detect_roles(sk)
    bone = _impact_joint(sk, s.impact_bone)
    head = _blend.role_index(sk, "head", rolemap)
    if s.impact_point is not None:
        point = np.asarray(s.impact_point, dtype=float)
    elif bone == head:
        point = ik.default_impact_point(base, bone, radius=s.head_radius, rolemap=rolemap)
    else:
        raise ValueError(f"setting 'impact_point': needed when the impact bone ({sk.names[bone]!r}) is not the head")
    world = base.forward_kinematics()
    target = ik.impact_target(base, bone, point, world)
    side = s.hand
    if side == "auto":
        k = min(reach_start + (1 if t_reach > 1 else 0), F - 1)  # as ik.reach_hand: the first frame moved
        dist = {}
        for sd in ("right", "left"):
            c = ik.palm_point(base, sd, rolemap=rolemap)
            h = ik.arm_joints(sk, sd, rolemap)[2]
            dist[sd] = float(np.linalg.norm(ik.contact_positions(base, h, c, world)[k] - target[k]))
        side = min(dist, key=lambda sd: (dist[sd], sd != "right"))
    contact = ik.palm_point(base, side, rolemap=rolemap)
    arc = "auto" if s.arc is None else tuple(s.arc)

    sk_arm = sk.descendants(ik.arm_joints(sk, side, rolemap)[0])
    cap = max(3 * t_reach, 3 * t_release, int(round(HAND_MAX_SECONDS * base.fps)))

    def profile_for(t_in, t_out):
        return ik.reach_profile(F, reach_start, t_in, hold_until=release_at, t_release=t_out, curve=s.hand_curve)

    def pops_of(profile, motion=None, swivel=None, path=None):
        """Worst pop ratio of the arm's joints around the reach and around the release
        (the rest of the body is the stages' business): of ``motion``, or of the two
        parts solved alone with ``swivel`` and ``path``."""
        out = []
        for lo, hi, rows in windows_fn(profile):
            if not rows:
                out.append(0.0)
                continue
            if motion is None:
                sl = slice(lo, hi)
                part = ik.reach_hand(base.frames(lo, hi), target[sl], profile.weight[sl], side,
                                     bump=profile.bump[sl], arc=arc, contact=contact, rolemap=rolemap,
                                     swivel=swivel, path=path).motion
            else:
                part = motion.frames(lo, hi)
            table = pop_table.table(part.world_positions()[:, sk_arm], [r[:3] for r in rows], offset=lo)
            out.append(max(row["pop_ratio"] for row in table))
        return out

    def lengthen(pops, t_in, t_out):
        if pops[0] > HAND_POP_LIMIT:
            t_in = min(int(np.ceil(t_in * pops[0] / HAND_POP_LIMIT)), release_at - reach_start, max(cap, t_in))
        if pops[1] > HAND_POP_LIMIT:
            t_out = min(int(np.ceil(t_out * pops[1] / HAND_POP_LIMIT)), max_release, max(cap, t_out))
        return t_in, t_out

    ref = pop_table.frame_reference()

    def swing_of(motion, profile):
        """Worst step of the arm from the start of the reach to the end of the release,
        over the largest nearby source step (``_Pops.frame_reference``)."""
        lo, hi = profile.reach[0], max(profile.release[1], profile.reach[1])
        arm = motion.frames(lo, hi).world_positions()[:, sk_arm]
        if len(arm) < 2:
            return 0.0
        steps = np.linalg.norm(np.diff(arm, axis=0), axis=-1).max(axis=1)
        return float((steps / np.maximum(ref[lo:hi - 1], 1e-300)).max())

    def solve(profile, swivel, path):
        return ik.reach_hand(base, target, profile, side, arc=arc, contact=contact, rolemap=rolemap,
                             swivel=swivel, path=path)

    # Each option: the reach and the release solved alone (cheap), lengthened where they
    # still pop; then the whole motion, whose arm must not swing round anywhere from the
    # reach to the release (ARM_STEP_LIMIT times the body's nearby steps).  The first
    # option that passes both is kept, else the one that fails least.
    best = None
    for swivel, path in HAND_OPTIONS:
        tr, tl = t_reach, t_release
        pops = pops_of(profile_for(tr, tl), swivel=swivel, path=path)
        for _ in range(4):
            if max(pops) <= HAND_POP_LIMIT:
                break
            t_in, t_out = lengthen(pops, tr, tl)
            if (t_in, t_out) == (tr, tl):
                break
            longer = pops_of(profile_for(t_in, t_out), swivel=swivel, path=path)
            if max(longer) >= max(pops):
                break  # slower does not help: the pop is not the hand's speed
            tr, tl, pops = t_in, t_out, longer
        profile = profile_for(tr, tl)
        reach = solve(profile, swivel, path)
        swing = swing_of(reach.motion, profile)
        score = (max(pops) > HAND_POP_LIMIT or swing > ARM_STEP_LIMIT, max(max(pops) / HAND_POP_LIMIT,
                                                                           swing / ARM_STEP_LIMIT))
        if best is None or score < best[0]:
            best = (score, reach, swivel, path, tr, tl, profile)
        if not score[0]:
            break
    _, reach, swivel, path, t_reach, t_release, profile = best

    # ik.palm_point measures the palm side on the motion it is given, so the palm of the
    # result is a little off the palm of the base (1.6 cm on the boxer): a fixed point of
    # "contact = palm of the result" (it converges by a factor of about 30 per round)
    # makes the palm anyone measures on the result the one that was put on the target.
    tol = 1e-3 * base.figure_height()
    for _ in range(3):
        new = ik.palm_point(reach.motion, side, rolemap=rolemap)
        if float(np.linalg.norm(new - contact)) <= tol:
            break
        contact = new
        reach = solve(profile, swivel, path)
    pops = pops_of(profile, reach.motion)
    if max(pops) > HAND_POP_LIMIT:
        # The whole motion's elbow hinge differs a little from the parts': one more round.
        t_in, t_out = lengthen(pops, t_reach, t_release)
        if (t_in, t_out) != (t_reach, t_release):
            longer_profile = profile_for(t_in, t_out)
            longer = solve(longer_profile, swivel, path)
            longer_pops = pops_of(longer_profile, longer.motion)
            if max(longer_pops) < max(pops):
                t_reach, t_release, profile, reach, pops = t_in, t_out, longer_profile, longer, longer_pops
    swing = swing_of(reach.motion, profile)
    info = {"options": {"swivel": swivel, "path": path, "reach_frames": t_reach, "release_frames": t_release,
                        "pop_ratio": [float(x) for x in pops], "arm_swing_ratio": swing},
            "bone": bone, "point": point, "contact": contact, "side": side, "profile": profile}
    return reach, info


# -- quality figures (issue 4 item 7) ------------------------------------------------------------------

def _jumps(pos: np.ndarray) -> np.ndarray:
    """Largest joint displacement from each frame to the next ``(F-1,)``."""
    if len(pos) < 2:
        return np.zeros(0)
    return np.linalg.norm(np.diff(pos, axis=0), axis=-1).max(axis=1)


def _source_reference(jumps: np.ndarray, frames, window: int) -> float:
    """Largest source jump within ``window`` frames of any of ``frames``."""
    f = np.asarray(frames, dtype=float)
    f = np.unique(np.round(f[np.isfinite(f)]).astype(np.int64))
    if len(f) == 0 or len(jumps) == 0:
        return 0.0
    mask = np.zeros(len(jumps) + 1, dtype=bool)
    for x in f:
        mask[max(0, x - window):min(len(mask), x + window + 1)] = True
    ok = mask[:-1] & mask[1:]  # jump i goes from frame i to i + 1
    return float(jumps[ok].max()) if ok.any() else 0.0


class _Pops:
    """Pop ratios of transitions (see :func:`quality_figures`), sources measured once."""

    def __init__(self, walk: Motion, reaction: Motion, source_frames, settings: PainSettings, fps: float):
        self.win = max(1, int(round(POP_WINDOW_SECONDS * fps)))
        self.jw = _jumps(walk.world_positions())
        self.jr = _jumps(reaction.world_positions())
        self.src = np.asarray(source_frames)

    def frame_reference(self) -> np.ndarray:
        """``(F-1,)``: for the step from each result frame to the next, the largest source
        jump within the window of the source frames of the result frames within the
        window of it (the transition rule, applied around every frame)."""
        win = self.win
        best = np.full(len(self.src), -np.inf)
        for jumps, cols in ((self.jw, (WALK_A, WALK_B)), (self.jr, (REACTION_A, REACTION_B))):
            if len(jumps) == 0:
                continue
            # near[x]: the largest jump joining two frames within win of source frame x.
            padded = np.concatenate((np.full(win, -np.inf), jumps, np.full(win + 1, -np.inf)))
            near = np.lib.stride_tricks.sliding_window_view(padded, 2 * win)[:len(jumps) + 1].max(axis=1)
            for c in cols:
                f = self.src[:, c]
                ok = np.isfinite(f)
                idx = np.clip(np.round(np.where(ok, f, 0)).astype(np.int64), 0, len(near) - 1)
                best = np.maximum(best, np.where(ok, near[idx], -np.inf))
        padded = np.concatenate((np.full(win, -np.inf), best, np.full(win, -np.inf)))
        ref = np.lib.stride_tricks.sliding_window_view(padded, 2 * win + 1).max(axis=1)
        # The step f -> f+1 is judged by the stricter of the windows around its two frames.
        return np.minimum(ref[:-1], ref[1:])

    def windows(self, num_frames: int, transitions) -> list:
        """``(kind, first, length, lo, hi)``: each transition with the result frames
        ``lo .. hi`` (inclusive) around it."""
        return [(kind, first, length, max(0, first - self.win), min(num_frames - 1, first + length + self.win))
                for kind, first, length in transitions]

    def table(self, pos: np.ndarray, transitions, offset: int = 0) -> list:
        """The pop figures of ``transitions``; ``pos`` are the world positions of result
        frames ``offset ..`` (enough of them to cover every transition's window)."""
        jr = _jumps(pos)
        win = self.win
        out = []
        for kind, first, _length, lo, hi in self.windows(offset + len(pos), transitions):
            a, b = lo - offset, hi - offset
            if a < 0:
                raise ValueError("positions do not cover the transition's window")
            result_jump = float(jr[a:b].max()) if b > a else 0.0
            rows = self.src[lo:hi + 1]
            ref_w = _source_reference(self.jw, rows[:, [WALK_A, WALK_B]].ravel(), win)
            ref_r = _source_reference(self.jr, rows[:, [REACTION_A, REACTION_B]].ravel(), win)
            ref = max(ref_w, ref_r)
            ratio = result_jump / ref if ref > 0 else (0.0 if result_jump == 0 else float("inf"))
            out.append({"kind": kind, "frame": int(first), "frames": [int(lo), int(hi)], "jump": result_jump,
                        "walk_jump": ref_w, "reaction_jump": ref_r, "pop_ratio": ratio})
        return out


def transition_list(stages, loop_frames, loop_first: int, source_frames, settings: PainSettings, fps: float) -> list:
    """Every transition of a timeline: ``(kind, first frame, frames it blends over)``.

    Stage boundaries (except the first stage), each jump of the hurt loop and each jump
    of the looped walk.  Does not mutate its inputs.
    """
    sec = lambda x: max(1, int(round(x * fps)))  # noqa: E731
    length = {name: last - first + 1 for name, first, last in stages}
    blends = {"impact": sec(settings.blend_seconds), "lower_return": sec(settings.return_seconds),
              "return": max(sec(settings.return_seconds), length.get("hand_release", 0)),
              "hand_reach": length.get("hand_reach", 0), "hand_release": length.get("hand_release", 0)}
    src = np.asarray(source_frames)
    inside_b = np.isfinite(src[:, WALK_B]) | np.isfinite(src[:, REACTION_B])
    out = []
    for name, first, last in stages:
        if name == "approach" or last < first:
            continue
        # A stage that starts with a jump inside one clip (the recovery) blends over it.
        run = int(np.argmin(inside_b[first:])) if not inside_b[first:].all() else len(src) - first
        out.append((name, int(first), max(blends.get(name, 0), run)))
    lf = np.asarray(loop_frames)
    for k in np.nonzero(lf[1:] != lf[:-1] + 1)[0] + 1:
        out.append(("loop_transition", int(loop_first + k), _loop_blend(settings, fps)))
    walk_b = src[:, WALK_B]
    inside = np.isfinite(walk_b)
    for k in np.nonzero(inside[1:] & ~inside[:-1])[0] + 1:
        out.append(("walk_cycle_jump", int(k), int(round(WALK_JUMP_SECONDS * fps))))
    return sorted(out, key=lambda t: t[1])


def quality_figures(final: Motion, stages, source_frames, walk: Motion, reaction: Motion, settings: PainSettings,
                    fps: float, *, loop_frames, walk_aligned: Motion, full_return: int, reach=None,
                    hand_info=None, pop_table=None) -> dict:
    """The figures of issue 4 item 7, measured on the result.

    ``transitions``: for every transition (:func:`transition_list`), the largest
    frame-to-frame jump of any joint's world position over the result frames from
    ``POP_WINDOW_SECONDS`` before it to the same after its blend, and the largest such
    jump in each source clip (prepared: result skeleton, output rate) over the source
    frames those result frames come from (``source_frames``), widened by the same
    window; ``pop_ratio`` = result / the larger source figure (limit ``POP_LIMIT``).
    ``worst_frame_ratio`` (at ``worst_frame``): the same rule around every frame.
    ``bone_length_error``: largest difference between a bone's length on any frame and
    its rest length (joints without position channels).  ``palm_error_max``: largest
    distance from the palm (``ik.palm_point`` of the result) to the target
    (``ik.impact_target``) over held frames (weight 1) where the target is within the
    arm's reach (``palm_error_contact``: the same with the contact the IK was given).
    ``loop_back_to_back_repeats``: windows of
    ``REPEAT_WINDOW_SECONDS`` of loop source frames that play twice in a row.
    ``final_walk_error``: largest joint distance between the result and
    ``walk_aligned`` after ``full_return``.  Does not mutate its inputs.
    """
    out = {}
    world = final.forward_kinematics()
    pos = world[0]
    sk = final.skeleton
    fixed = np.nonzero((sk.parents >= 0) & ~sk.position_channels)[0]
    lengths = np.linalg.norm(pos[:, fixed] - pos[:, sk.parents[fixed]], axis=-1)
    rest = np.linalg.norm(sk.offsets[fixed], axis=-1)
    out["bone_length_error"] = float(np.abs(lengths - rest).max()) if len(fixed) else 0.0

    loop_first = [st for st in stages if st[0] == "hurt_loop"][0][1]
    pops = pop_table if pop_table is not None else _Pops(walk, reaction, source_frames, settings, fps)
    trans = pops.table(pos, transition_list(stages, loop_frames, loop_first, source_frames, settings, fps))
    out["transitions"] = trans
    out["worst_pop_ratio"] = max((t["pop_ratio"] for t in trans), default=0.0)
    out["pop_limit"] = POP_LIMIT
    # The same rule around every frame, not only around the transitions (stricter: a
    # step is judged by the window of each of its frames).
    steps = _jumps(pos)
    if len(steps):
        ratio = steps / np.maximum(pops.frame_reference(), 1e-300)
        k = int(np.argmax(ratio))
        out["worst_frame_ratio"] = float(ratio[k])
        out["worst_frame"] = k

    if reach is not None:
        # The palm as anyone measures it on the result (ik.palm_point), and the one the
        # IK was given (they differ by the fixed point's last step, well under a mm).
        target = ik.impact_target(final, hand_info["bone"], hand_info["point"], world)
        palm = ik.palm_point(final, reach.side)
        held = (reach.weight >= 1.0) & reach.reachable
        for key, c in (("palm_error_max", palm), ("palm_error_contact", reach.contact)):
            err = np.linalg.norm(ik.contact_positions(final, reach.joints[2], c, world) - target, axis=-1)
            out[key] = float(err[held].max()) if held.any() else 0.0
        out["held_frames"] = int((reach.weight >= 1.0).sum())
        out["unreachable_held_frames"] = int(((reach.weight >= 1.0) & ~reach.reachable).sum())

    frames = np.asarray(loop_frames)
    w1 = max(1, int(round(REPEAT_WINDOW_SECONDS * fps)))
    repeats = 0
    if len(frames) >= 2 * w1:
        win_view = np.lib.stride_tricks.sliding_window_view(frames, w1)
        repeats = int(np.all(win_view[:-w1] == win_view[w1:], axis=1).sum())
    out["loop_back_to_back_repeats"] = repeats

    done = int(full_return)
    lr_first = [st for st in stages if st[0] == "lower_return"][0][1]
    if done < len(pos):
        wal = walk_aligned.world_positions()[done - lr_first:]
        out["final_walk_error"] = float(np.abs(pos[done:] - wal[:len(pos) - done]).max())
        out["final_walk_frames"] = int(len(pos) - done)
    else:
        out["final_walk_error"] = 0.0
        out["final_walk_frames"] = 0
    return out
