"""Stage ``return``: the upper body blends into the walk too and the hand lets go; then
the plain walk (docs/design.md §6, §9).  (``return`` is a keyword, hence the module's name.)"""

from __future__ import annotations

from .context import Context, StagePart
from .walk_off import WalkOff


def build(ctx: Context, walk_off: WalkOff) -> StagePart:
    """The walk-off after lower_return, to the end of the result."""
    return walk_off.stage("return", walk_off.lower_frames, walk_off.num_frames, ctx.reaction.hips_index())
