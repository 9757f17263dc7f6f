"""Stage ``hurt_loop``: a motion-graph loop over the reaction's stationary stretch while
the pain is above ``theta_lower`` (docs/design.md §5, §9).

The loop starts on the reaction frame after the impact stage's last one (its reference
posture); its random walk aims at the last frame of its motion graph (the latest posture
it can reach, so the recovery replays as little of the stationary stretch as the graph
allows) and ends on a natural run.  Nothing assumes the loop is standing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import motiongraph
from ..motion import Motion
from ..settings import PainSettings
from .context import Context, StagePart
from .impact import Impact
from .sources import SourceFrames


@dataclass(frozen=True)
class HurtLoop:
    part: StagePart
    frames: np.ndarray     # (n,) int: the reaction frame of every loop frame
    report: object         # motiongraph.LoopReport
    exit_frame: int        # the last source frame of the loop's motion graph
    graph: object          # motiongraph.LoopGraph (positions of every frame, d_threshold)


def blend_frames(s: PainSettings, fps: float) -> int:
    """Frames of each motion-graph transition's blend (settings.loop_blend_*)."""
    return max(1, int(s.loop_blend_frames), int(round(s.loop_blend_seconds * fps)))


def _loop_graph(R_al: Motion, first: int, last: int, s: PainSettings):
    try:
        return motiongraph.loop_graph(R_al, first, last, s.loop_delta, s.loop_threshold)
    except ValueError as exc:
        raise ValueError(f"setting 'loop_range': frames {first}..{last} (at {R_al.fps:g} fps) cannot be "
                         f"looped: {exc}") from None


def _transition_sources(frames: np.ndarray, blend: int) -> SourceFrames:
    """Sources of the loop's frames: inside a transition's blend the pose mixes the old
    run's continuation in."""
    n = len(frames)
    sources = SourceFrames.empty(n)
    sources.reaction[:] = frames
    for j in np.nonzero(frames[1:] != frames[:-1] + 1)[0] + 1:
        m = np.arange(j, min(j + blend, n))
        sources.reaction_in[m] = frames[j - 1] + 1 + (m - j)
    return sources


def build(ctx: Context, impact: Impact, first_frame: int) -> HurtLoop:
    """The loop, starting on result frame ``first_frame``, as long as the schedule says.
    Raises ValueError naming ``loop_range`` when the stretch cannot be looped."""
    s, rg = ctx.settings, ctx.ranges
    n_loop = ctx.schedule.loop_length(first_frame)
    R_al = impact.reaction
    prepared = _loop_graph(R_al, rg.loop_first, rg.loop_last, s)
    exit_frame = int(prepared.graph.frames[-1])
    loop, loop_rep = motiongraph.synthesize_loop(
        R_al, n_loop, first=rg.loop_first, last=rg.loop_last, seed=s.seed, delta=s.loop_delta,
        d_threshold=s.loop_threshold, blend_frames=blend_frames(s, ctx.fps), end_frame=exit_frame,
        prepared=prepared)
    frames = np.asarray(loop_rep.frames, dtype=np.int64)
    if frames[0] != rg.loop_reference:
        raise RuntimeError(f"the hurt loop starts on frame {frames[0]}, not on its reference {rg.loop_reference}")
    sources = _transition_sources(frames, loop_rep.blend_frames)
    return HurtLoop(StagePart("hurt_loop", loop, sources), frames, loop_rep, exit_frame, prepared)
