"""Stage ``approach``: the walk before the hit (docs/design.md §9)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..motion import Motion
from .context import Context, StagePart
from .sources import SourceFrames
from .walk import walk_source


@dataclass(frozen=True)
class Approach:
    part: StagePart
    walk: Motion            # the walk from its start, approach + blend frames (the impact blends out of it)
    walk_sources: np.ndarray  # (n, 2): walk frame shown, incoming one inside a jump's blend


def build(ctx: Context) -> Approach:
    """``schedule.approach`` frames of the walk from ``ranges.walk_start`` (looped over
    its gait cycle if the clip runs out)."""
    n_app, t_b = ctx.schedule.approach, ctx.schedule.blend
    rg = ctx.ranges
    walk, src = walk_source(ctx.walk, rg.walk_start, rg.walk_last, n_app + t_b, ctx.settings.blend_curve,
                            rg.walk_cycle)
    sources = SourceFrames.empty(n_app)
    sources.walk[:] = src[:n_app, 0]
    sources.walk_in[:] = src[:n_app, 1]
    return Approach(StagePart("approach", walk.frames(0, n_app), sources), walk, src)
