"""The walk clip as the timeline plays it (docs/design.md §9).

The walking stretch is the clip's longest stretch of forward walking
(:func:`walking_range`: moving, travelling within ``FORWARD_DEGREES`` of the facing,
turning slower than ``TURN_DEGREES_PER_SECOND``), so that neither the approach nor the
restart starts from a sideways step, a turn on the spot or a U-turn.  The approach walks,
and the walk that the return blends into restarts, from where that stretch is steady
(:func:`steady_start`), the restart's playback speed ramping from 0 to 1
(:func:`restart_times`).  When the walking stretch runs out, the walk is looped over a
gait cycle found in it (:func:`walk_cycle`: the pair of frames whose postures and
velocities match best, at least ``WALK_CYCLE_SECONDS`` apart), each jump aligned and
blended (:func:`walk_source`).  :func:`steer` turns a walk along its way (its path and
its facing together), which the walk-off uses to keep a heading.
"""

from __future__ import annotations

import numpy as np

from .. import anatomy, contacts, curves, motiongraph, quat
from .. import blend as _blend
from ..motion import Motion, concat

WALK_CYCLE_SECONDS = 0.8    # shortest gait cycle the walk is looped over
WALK_JUMP_SECONDS = 0.2     # blend at each jump of the looped walk
WALK_SEARCH_SECONDS = 6.0   # the gait cycle is searched in the walking stretch's last seconds
STEADY_SPEED = 0.9          # the walk is used from where its speed reaches this share of its median
FORWARD_DEGREES = 30.0      # forward walking: the travel within this of the facing...
TURN_DEGREES_PER_SECOND = 45.0  # ...and the heading (over 1 s) turning slower than this
HEADING_SECONDS = 1.0       # the heading of a walk is its facing averaged over this (a gait cycle)
MIN_FORWARD_SECONDS = 1.6   # a forward stretch shorter than this (two gait cycles) is not used
SMOOTH_SHARE = 1.1          # the approach shifts to the first step whose blend peaks within this of the smoothest


def ground_velocity(W: Motion, seconds: float = 0.5, world=None) -> np.ndarray:
    """The root-motion joint's ground-plane velocity ``(F, 3)`` (units per second), its
    displacement over ``seconds`` centred on each frame (shortened at the clip's ends).
    Does not mutate ``W``."""
    root = W.root_positions(world)
    F = len(root)
    if F < 2:
        return np.zeros((F, 3))
    half = max(1, int(round(seconds * W.fps / 2.0)))
    i = np.arange(F)
    a, b = np.clip(i - half, 0, F - 1), np.clip(i + half, 0, F - 1)
    v = (root[b] - root[a]) * (W.fps / (b - a))[:, None]
    up = W.up_vector
    return v - (v @ up)[:, None] * up


def forward_frames(W: Motion, world=None) -> np.ndarray:
    """``(F,)`` bool: frames where the walk walks forward: the root moves (not
    :func:`motiongraph.stationary_frames`), its travel (over 0.5 s) is within
    ``FORWARD_DEGREES`` of the facing (averaged over ``HEADING_SECONDS``) and that
    heading turns slower than ``TURN_DEGREES_PER_SECOND``.  Does not mutate ``W``."""
    world = world if world is not None else W.forward_kinematics()
    half = max(1, int(round(HEADING_SECONDS * W.fps / 2.0)))
    fwd = anatomy.facing(W, world=world, window=half)
    vel = ground_velocity(W, 0.5, world)
    speed = np.linalg.norm(vel, axis=-1)
    cos = np.sum(vel * fwd, axis=-1) / np.maximum(speed, 1e-300)
    turn = np.abs(np.gradient(np.unwrap(anatomy.heading(W, world=world, window=half)))) * W.fps \
        if W.num_frames > 1 else np.zeros(W.num_frames)
    moving = ~motiongraph.stationary_frames(W, world=world)
    return moving & (cos >= np.cos(np.radians(FORWARD_DEGREES))) & (turn <= np.radians(TURN_DEGREES_PER_SECOND))


def _longest_run(mask: np.ndarray):
    """``(first, last)`` of the longest run of True in ``mask``, or None."""
    starts, stops = motiongraph.runs(mask)
    if not len(starts):
        return None
    k = int(np.argmax(stops - starts))
    return int(starts[k]), int(stops[k] - 1)


def walking_range(walk: Motion) -> tuple:
    """(first, last) frames of the walk clip's longest stretch of forward walking
    (:func:`forward_frames`), or, when none lasts ``MIN_FORWARD_SECONDS``, of moving root;
    frames that are not part of the motion (``contacts.stray_frames``) left out with a
    warning.

    Raises ValueError when the root never moves.  Does not mutate ``walk``.
    """
    world = walk.forward_kinematics()
    moving = contacts.without_stray(~motiongraph.stationary_frames(walk, world=world), walk,
                                    "the default walk range", world)
    best = _longest_run(moving & forward_frames(walk, world))
    if best is not None and best[1] - best[0] + 1 >= MIN_FORWARD_SECONDS * walk.fps:
        return best
    best = _longest_run(moving)
    if best is None:
        raise ValueError(f"the walk clip {walk.name!r} never moves; give walk_range")
    return best


def walk_cycle(W: Motion, first: int, last: int) -> tuple:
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


def steady_start(W: Motion, first: int, last: int) -> int:
    """The first frame of ``first .. last`` where the walk's root ground speed (over
    0.5 s) reaches ``STEADY_SPEED`` of the stretch's median: walks start from rest,
    or (the CMU one) rise from a dip first, and neither is the walk to approach with
    or to restart (the restart's own slowness comes from the speed ramp)."""
    speed = motiongraph.ground_speed(W, 0.5)[first:last + 1]
    if len(speed) == 0:
        return first
    return first + int(np.argmax(speed >= STEADY_SPEED * np.median(speed)))


def walk_source(W: Motion, first: int, last: int, num_frames: int, curve: str, cycle) -> tuple:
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


def smoothest_start(W: Motion, first: int, last: int, cycle, curve: str, n_before: int, reaction: Motion,
                    frame: int, t_b: int, align: str = "ground") -> int:
    """The walk frame to play ``n_before`` frames from before blending into ``reaction``
    at ``frame`` over ``t_b`` frames: ``first`` shifted by less than a gait cycle (the
    cycle's length, at most ``WALK_CYCLE_SECONDS`` and a half) to the first shift whose
    blend (two frames either side) peaks, in joint acceleration, within ``SMOOTH_SHARE``
    of the smoothest shift's: the walk stays as near its steady start as that allows
    (the peak is flat around its minimum, and a start further on replays more of the
    gait cycle within the approach).  The candidate blends are made at once, aligned as
    :func:`blend.alignment` aligns.  A walk blended
    at the wrong step swings its moving foot across to where the reaction's foot stands
    within the blend; at the matching step the feet are where the reaction's are
    (docs/design.md §2).  Does not mutate its inputs."""
    t_b = int(t_b)
    if t_b < 2 or n_before < 2:
        return first
    span = int(round(1.5 * WALK_CYCLE_SECONDS * W.fps))
    if cycle is not None:   # walk_source plays from a frame at least a jump's blend before b
        a, b = cycle
        span = min(span, b - a, b - max(2, min(int(round(WALK_JUMP_SECONDS * W.fps)), b - a)) - first)
    if span < 2:
        return first
    walk, _ = walk_source(W, first, last, n_before + t_b + span + 2, curve, cycle)
    walk = walk.frames(n_before - 2)
    n = t_b + 4
    into = reaction.take(np.clip(np.arange(frame - 2, frame - 2 + n), 0, reaction.num_frames - 1))
    ww, wr = walk.forward_kinematics(), into.forward_kinematics()
    pw, pr = ww[0], wr[0]
    k = np.arange(span)
    h, up = reaction.hips_index(), W.up_vector
    pivot, target = pr[2, h], pw[k + 2, h]          # aligned on the blend's first frame
    turn = np.zeros(span)
    if align == "ground":
        turn = anatomy.heading(walk, world=ww)[k + 2] - anatomy.heading(into, world=wr)[2]
    offset = target - pivot
    if align == "ground":
        offset -= (offset @ up)[:, None] * up
    elif align == "none":
        offset[:] = 0.0
    rep = np.repeat(k, n)
    move = _blend.Alignment(_blend.yaw(walk, turn[rep]), pivot, offset[rep])
    frames = (k[:, None] + np.arange(n)[None]).ravel()
    moved = _blend.transform_root(into.take(np.tile(np.arange(n), span)), move)
    r = np.concatenate(([0.0, 0.0], curves.ratio(curve, t_b), [1.0, 1.0]))
    mix = _blend.blend_postures(walk.take(frames), moved, np.tile(r, span), root_joint=h)
    p = mix.world_positions().reshape((span, n) + pw.shape[1:])
    acc = np.linalg.norm(p[:, 2:] - 2.0 * p[:, 1:-1] + p[:, :-2], axis=-1).max(axis=(1, 2))
    return first + int(np.argmax(acc <= SMOOTH_SHARE * acc.min()))


def restart_times(num_frames: int, ramp: int, curve: str) -> np.ndarray:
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


def walk_heading(W: Motion, world=None) -> np.ndarray:
    """``(F,)`` radians, unwrapped: the walk's heading, its facing averaged over
    ``HEADING_SECONDS`` (the pelvis's yaw swing of each step averages out).  Does not
    mutate ``W``."""
    half = max(1, int(round(HEADING_SECONDS * W.fps / 2.0)))
    return np.unwrap(anatomy.heading(W, world=world, window=half))


def steer(W: Motion, turn) -> Motion:
    """``W`` turned along its way by ``turn`` ``(F,)`` radians about the up axis, frame
    by frame: each frame's facing turns by ``turn[f]`` and each step of the root-motion
    joint's ground path by the turn of the frame it starts from, so the path bends with
    the facing (travel and facing keep their angle) and frame 0 stays where it is.
    Returns a new Motion; ``W`` is not mutated."""
    turn = np.asarray(turn, dtype=float)
    root = W.root_positions()
    up = W.up_vector
    q = _blend.yaw(W, turn)
    step = np.diff(root, axis=0)
    step -= (step @ up)[:, None] * up
    path = root.copy()
    path[1:] = root[0] + np.cumsum(quat.rotate(q[:-1], step), axis=0)
    path += (root @ up)[:, None] * up - (path @ up)[:, None] * up
    move = _blend.Alignment(q, root, path - root)
    return _blend.transform_root(W, move)
