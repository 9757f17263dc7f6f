"""Stage ``hurt_loop`` made from an idle clip the user chose (docs/design.md §5).

A standing or hurting idle, on any skeleton, replaces the reaction's stationary stretch
as the loop's motion-graph material.  :func:`attach` puts it on the output skeleton
(retargeted as the walk is), at the output rate, on the reaction's floor, turned and
placed so its first frame stands where the reaction's loop would start, and appends it
to the prepared reaction clip: from frame ``N`` (the reaction's length) a hold of the
idle's first pose for ``PAD_SECONDS``, then the idle's frames.  So every later stage and
every quality figure reads the idle's frames as source frames of the one reaction clip
(the hold keeps the figures' windows around a source frame from reaching across the seam).

:func:`build` loops that material (every frame of it, as a settled tail is looped; the
transition threshold grown while the graph has no cycle), varies it as the reaction's
loop is varied, then blends in from the reaction frame after the impact (the impact's
last pose goes on) into the idle over ``EDGE_SECONDS``, and out of it into the reaction's
loop range over the same, so its last frame is the reaction's last loop frame and the
recovery plays on from there.  The report's ``loop_material`` is "idle clip"; its
``loop_note`` says only what had to be done to make the idle loop (a grown threshold).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .. import blend as _blend
from .. import contacts, motiongraph, quat
from ..motion import Motion, concat
from . import hurt_loop
from .context import Context, StagePart, onto_output
from .impact import Impact
from .ranges import clip_range
from .sources import SourceFrames

MIN_SECONDS = 1.0    # the least idle material a loop is made from
PAD_SECONDS = 1.0    # the hold of the idle's first pose between the reaction and the idle
EDGE_SECONDS = 0.5   # the blends into the idle and out of it


@dataclass(frozen=True)
class IdleMaterial:
    """Where the idle clip sits in the extended reaction clip (output-rate frames)."""

    first: int            # its first frame of loop material
    last: int             # its last
    source_first: int     # the idle clip's frame (at the output rate) that ``first`` shows
    reaction_frames: int  # the reaction's own frames (before the hold and the idle)
    name: str             # the idle clip's name


def _check(idle, reaction: Motion) -> None:
    """ValueError naming the idle clip when it is not a clip in the reaction's space."""
    if not isinstance(idle, Motion):
        raise ValueError(f"idle clip: expected a Motion (a clip read with painanim.bvh.read), got "
                         f"{type(idle).__name__}")
    if idle.num_frames == 0:
        raise ValueError(f"idle clip {idle.name or ''!r}: it has no frames")
    if idle.up != reaction.up or idle.unit != reaction.unit:
        raise ValueError(f"idle clip {idle.name or ''!r}: in another space ({idle.up} up, {idle.unit}) than the "
                         f"reaction ({reaction.up} up, {reaction.unit}); convert it (e.g. space.to_blender) first")


def _range(idle: Motion, on: Motion, ctx: Context) -> tuple:
    """``(first, last)`` of the idle's material at the output rate: ``settings.idle_range``
    or the whole clip; ValueError naming the setting or the clip when it is shorter
    than ``MIN_SECONDS``."""
    s, fps = ctx.settings, ctx.fps
    if s.idle_range is not None:
        first, last = clip_range(s.idle_range, "idle_range", idle.fps, fps, on.num_frames, idle.num_frames,
                                 s.range_unit == "seconds")
        unit = "seconds" if s.range_unit == "seconds" else "frames"
        who = f"setting 'idle_range': {unit} {list(s.idle_range)} of the idle clip {idle.name or ''!r}"
    else:
        first, last = 0, on.num_frames - 1
        who = f"idle clip {idle.name or ''!r}: the whole clip"
    need = max(2, int(np.ceil(MIN_SECONDS * fps - 1e-9)))
    if last - first + 1 < need:
        raise ValueError(f"{who} lasts {(last - first + 1) / fps:.2g} s ({last - first + 1} frames at {fps:g} fps); "
                         f"an idle to loop needs at least {MIN_SECONDS:g} s")
    return first, last


def attach(ctx: Context, idle: Motion) -> Context:
    """``ctx`` with the idle clip appended to its reaction (see the module doc) and its
    :class:`IdleMaterial` as ``ctx.idle``; the reaction's own frames, their forward
    kinematics and the ranges are unchanged.  Raises ValueError naming the idle clip
    (or ``idle_range``) when it cannot be used.  Mutates nothing."""
    R = ctx.reaction
    _check(idle, R)
    on = onto_output(idle, R)
    first, last = _range(idle, on, ctx)
    part = on.frames(first, last + 1)
    lift = contacts.floor_height(R, ctx.reaction_world) - contacts.floor_height(part)
    part = _blend.align(contacts.lift(part, lift), 0, R, ctx.ranges.loop_reference, "ground")
    pad = max(1, int(round(PAD_SECONDS * ctx.fps)))
    hold = part.take(np.zeros(pad, dtype=np.int64))   # the idle's first pose, held
    tail = concat([hold, part], R)
    world = tuple(np.concatenate((a, b)) for a, b in zip(ctx.reaction_world, tail.forward_kinematics()))
    N = R.num_frames
    material = IdleMaterial(N + pad, N + pad + last - first, first, N, idle.name or "")
    return dataclasses.replace(ctx, reaction=concat([R, tail], R), reaction_world=world, idle=material,
                               ranges=dataclasses.replace(ctx.ranges, loop_material="idle clip"))


def _graphs(M: Motion, mat: IdleMaterial, s):
    """``(LoopGraph, hurt_loop.Attempt)``: every frame of the idle as material, tabu
    window at most ``hurt_loop.TAIL_TABU_SHARE`` of it; the threshold grown while the
    graph has no cycle (:func:`hurt_loop.growing`, :func:`hurt_loop.loop_graphs`).
    Raises ValueError naming the idle clip when it cannot be looped."""
    tabu = min(motiongraph.TABU_SECONDS, hurt_loop.TAIL_TABU_SHARE * (mat.last - mat.first + 1) / M.fps)
    attempts = hurt_loop.growing(hurt_loop.Attempt(mat.first, np.inf, np.inf, s.loop_threshold, tabu), M,
                                 "the idle's transition threshold grown to {:.3g} (its graph had no cycle)")
    errors = (lambda a, exc: f"idle clip {mat.name!r}: cannot be looped: {exc}",
              lambda error: f"idle clip {mat.name!r}: its {mat.last - mat.first + 1} frames cannot be looped: "
                            f"{error}")
    return next(hurt_loop.loop_graphs(M, mat.last, attempts, errors))


def _edges(s, rg, fps: float, mat: IdleMaterial, n_loop: int) -> tuple:
    """``(frames into the idle, frames out of it)``: ``EDGE_SECONDS`` each, at least a
    loop jump's blend, fewer when the loop or the reaction's loop range is shorter."""
    k = max(hurt_loop.blend_frames(s, fps), int(round(EDGE_SECONDS * fps)))
    room = rg.loop_last - rg.loop_reference + 1
    k_out = max(1, min(k, n_loop // 2, room))
    k_in = max(1, min(k, n_loop - k_out, mat.reaction_frames - rg.loop_reference))
    return k_in, k_out


def _shift(M: Motion, frame: int, onto: Motion, at: int) -> Motion:
    """``M`` moved on the ground (not turned) so its root at ``frame`` is over ``onto``'s at ``at``."""
    move = _blend.alignment(M, frame, onto, at, "ground")
    return _blend.transform_root(M, _blend.Alignment(quat.identity(), move.pivot, move.offset))


def build(ctx: Context, impact: Impact, first_frame: int) -> hurt_loop.HurtLoop:
    """The loop over the idle material (see the module doc), starting on result frame
    ``first_frame``, as long as the schedule says; its last frame shows reaction frame
    ``ranges.loop_last`` (moved on the ground to where the loop ended).  A copy of the
    one a bake before made when the clip, the material, the length, the rate, the
    ranges and the settings it reads are the same (``hurt_loop.CACHE``).  Raises
    ValueError naming the idle clip when it cannot be looped."""
    n_loop = ctx.schedule.loop_length(first_frame)
    return hurt_loop.CACHE.call(_build, impact.reaction, (n_loop, ctx.fps, ctx.idle), (ctx.settings, ctx.ranges))


def _build(M: Motion, n_loop: int, fps: float, mat: IdleMaterial, s, rg) -> hurt_loop.HurtLoop:
    """:func:`build` of ``n_loop`` frames over ``M`` (the aligned reaction with the idle
    appended) with the material ``mat``, the settings ``s`` and the ranges ``rg``."""
    k_in, k_out = _edges(s, rg, fps, mat, n_loop)
    exit_at = rg.loop_last - k_out + 1
    prepared, attempt = _graphs(M, mat, s)
    loop, rep = motiongraph.synthesize_loop(
        M, n_loop, first=mat.first, last=mat.last, seed=s.seed, d_threshold=prepared.graph.d_threshold,
        blend_frames=hurt_loop.blend_frames(s, fps), end_frame=exit_at, prepared=prepared, **attempt.options())
    frames = np.asarray(rep.frames, dtype=np.int64)
    loop, (shown, other) = hurt_loop.vary(loop, frames, s.seed, rep.blend_frames)
    going_on = M.frames(rg.loop_reference, rg.loop_reference + k_in)
    body = _blend.blend(going_on, 0, loop, 0, k_in, curve=s.blend_curve, align="none")
    cut = n_loop - k_out
    out = _blend.blend(body, cut, _shift(M, exit_at, body, cut), exit_at, k_out, curve=s.blend_curve,
                       align="none").frames(0, n_loop)
    sources = SourceFrames.empty(n_loop)
    sources.reaction[:] = shown
    sources.reaction_in[:] = other
    sources.reaction_in[:k_in] = rg.loop_reference + np.arange(k_in)
    sources.reaction_in[cut:] = shown[cut:]
    sources.reaction[cut:] = exit_at + np.arange(k_out)
    frames = np.rint(sources.reaction).astype(np.int64)
    return hurt_loop.HurtLoop(StagePart("hurt_loop", out.replace(name="hurt loop"), sources), frames, rep,
                              int(rg.loop_last), prepared, attempt.note)
