"""Stage ``approach``: the walk before the hit (docs/design.md §9)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion import Motion
from .context import Context, StagePart
from .sources import SourceFrames
from .walk import smoothest_start, walk_source


@dataclass(frozen=True)
class Approach:
    part: StagePart
    walk: Motion            # the walk from its start, approach + blend frames (the impact blends out of it)
    walk_sources: np.ndarray  # (n, 2): walk frame shown, incoming one inside a jump's blend


def start(ctx: Context) -> int:
    """The approach's first walk frame: ``ranges.walk_start``, shifted to the step that
    blends into the reaction smoothly (:func:`walk.smoothest_start`) unless the walk
    range is the user's (``ranges.walk_given``; the range found, locked, is shifted alike)."""
    s, sch, rg = ctx.settings, ctx.schedule, ctx.ranges
    if rg.walk_given:
        return rg.walk_start
    return smoothest_start(ctx.walk, rg.walk_start, rg.walk_last, rg.walk_cycle, s.blend_curve, sch.approach,
                           ctx.reaction, rg.reaction_first, sch.blend, s.align)


def build(ctx: Context) -> Approach:
    """``schedule.approach`` frames of the walk from :func:`start` (looped over its gait
    cycle if the clip runs out)."""
    n_app, t_b = ctx.schedule.approach, ctx.schedule.blend
    rg = ctx.ranges
    walk, src = walk_source(ctx.walk, start(ctx), rg.walk_last, n_app + t_b, ctx.settings.blend_curve,
                            rg.walk_cycle)
    sources = SourceFrames.empty(n_app)
    sources.walk[:] = src[:n_app, 0]
    sources.walk_in[:] = src[:n_app, 1]
    return Approach(StagePart("approach", walk.frames(0, n_app), sources), walk, src)
