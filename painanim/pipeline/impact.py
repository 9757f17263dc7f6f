"""Stage ``impact``: the blend from the walk into the reaction at the hit, then the
reaction (stagger, fall, ...) up to the stationary stretch (docs/design.md §2, §9)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import blend as _blend
from ..motion import Motion
from .approach import Approach
from .context import Context, StagePart
from .sources import SourceFrames


@dataclass(frozen=True)
class Impact:
    part: StagePart
    reaction: Motion   # the whole reaction aligned on the walk at the hit: what the loop and recovery show


def build(ctx: Context, approach: Approach) -> Impact:
    """Blend (``schedule.blend`` frames, ``settings.blend_curve``, ``settings.align``)
    from the approach's walk into the reaction's hit frame, and play the reaction to the
    frame before the loop's reference posture.  Raises ValueError when the loop starts
    within the blend."""
    s, rg = ctx.settings, ctx.ranges
    n_app, t_b = ctx.schedule.approach, ctx.schedule.blend
    full = _blend.blend(approach.walk, n_app, ctx.reaction, rg.reaction_first, t_b, curve=s.blend_curve,
                        align=s.align)
    aligned = _blend.align(ctx.reaction, rg.reaction_first, approach.walk, n_app, s.align)
    n_impact = rg.loop_reference - rg.reaction_first
    if n_impact < t_b:
        raise ValueError(f"setting 'loop_range': the loop starts {n_impact} frames after the hit, within the "
                         f"{t_b}-frame blend into the reaction (blend_seconds)")
    sources = SourceFrames.empty(n_impact)
    sources.walk[:t_b] = approach.walk_sources[n_app:n_app + t_b, 0]
    sources.walk_in[:t_b] = approach.walk_sources[n_app:n_app + t_b, 1]
    sources.reaction[:] = np.arange(rg.reaction_first, rg.loop_reference)
    return Impact(StagePart("impact", full.frames(n_app, n_app + n_impact), sources), aligned)
