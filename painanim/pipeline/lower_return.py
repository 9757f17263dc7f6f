"""Stage ``lower_return``: the lower body walks off while the upper body stays hurt and
the hand holds the impact point (docs/design.md §6, §9)."""

from __future__ import annotations

from .context import Context, StagePart
from .walk_off import WalkOff


def build(ctx: Context, walk_off: WalkOff) -> StagePart:
    """The first ``walk_off.lower_frames`` frames of the walk-off."""
    return walk_off.stage("lower_return", 0, walk_off.lower_frames, ctx.reaction.hips_index())
