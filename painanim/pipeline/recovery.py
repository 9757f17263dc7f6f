"""Stage ``recovery``: the rest of the reaction clip (getting up), on from the latest
posture the loop reaches (docs/design.md §9).

The loop's walk ends near its graph's exit, not always on it.  Where the two postures are
close enough (``JOIN_FACTOR`` times the loop's ``d_threshold``) and the clip goes on for
at least ``JOIN_FACTOR`` times the join's blend after the exit, one more transition,
blended over longer the farther they are, takes it to the frame after the exit, so the
recovery starts there whatever the loop's length; else the reaction plays on from the
loop's last frame (a loop made of the clip's settled end has no more than its own still
frames after the exit: a blend over all of them would slide the feet).  The loop's ground
offset (the root carried across its jumps) stays on, so the recovery goes on from where
the loop stopped.  Empty when the clip ends there.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import blend as _blend
from .. import motiongraph
from .context import Context, StagePart
from .hurt_loop import HurtLoop
from .impact import Impact
from .sources import SourceFrames

JOIN_FACTOR = 2.0   # the loop may join the recovery across this many d_threshold (and blends of clip left)


@dataclass(frozen=True)
class Recovery:
    part: StagePart
    join_frames: int          # frames of the join's blend (0: played on from the loop's last frame)
    first_source: int | None  # the reaction frame the recovery starts from (None: empty)
    last_source: int          # the last reaction frame shown by the loop or the recovery


def _join(ctx: Context, impact: Impact, loop: HurtLoop) -> tuple:
    """``(join frames k, recovery source frames, recovery frames before the ground offset)``."""
    R_al, r_last = impact.reaction, ctx.ranges.reaction_last
    s_end, exit_frame = int(loop.frames[-1]), loop.exit_frame
    b = loop.report.blend_frames
    d_threshold = loop.graph.graph.d_threshold
    positions = loop.graph.positions
    gap = float(motiongraph.posture_distance(positions[s_end], positions[exit_frame]))
    k = 0
    if s_end != exit_frame and gap < JOIN_FACTOR * d_threshold:
        k = int(min(JOIN_FACTOR * b, max(b, np.ceil(b * gap / d_threshold))))
    if k and r_last - exit_frame >= JOIN_FACTOR * k:
        src = np.arange(exit_frame + 1, r_last + 1)
        settle = max(1, int(round(motiongraph.ROOT_SETTLE_SECONDS * ctx.fps)))
        rec = motiongraph.blend_transitions(R_al, np.concatenate(([s_end], src)), k,
                                            root_settle_frames=settle).frames(1)
        return k, src, rec
    src = np.arange(s_end + 1, r_last + 1)
    return 0, src, R_al.frames(s_end + 1, r_last + 1)


def build(ctx: Context, impact: Impact, loop: HurtLoop) -> Recovery:
    """The recovery after ``loop``."""
    k, src, rec = _join(ctx, impact, loop)
    s_end = int(loop.frames[-1])
    sources = SourceFrames.empty(len(src))
    sources.reaction[:] = src
    if not len(src):
        return Recovery(StagePart("recovery", None, sources), k, None, s_end)
    if k:
        sources.reaction_in[:k] = s_end + 1 + np.arange(k)
    R_al = impact.reaction
    hip, g_axes = ctx.reaction.hips_index(), list(ctx.reaction.ground_axes)
    offset = np.zeros(3)
    end_pos = loop.part.motion.frames(loop.part.num_frames - 1).world_positions()[0, hip]
    offset[g_axes] = (end_pos - R_al.frames(s_end, s_end + 1).world_positions()[0, hip])[g_axes]
    return Recovery(StagePart("recovery", _blend.translate(rec, offset), sources), k, int(src[0]), int(src[-1]))
