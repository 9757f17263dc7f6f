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

GROW_STEPS = 4         # a graph without a cycle: its threshold doubles at most this many times
TAIL_TABU_SHARE = 0.45  # a settled tail's tabu window: at most this share of its length


@dataclass(frozen=True)
class HurtLoop:
    part: StagePart
    frames: np.ndarray     # (n,) int: the reaction frame of every loop frame
    report: object         # motiongraph.LoopReport
    exit_frame: int        # the last source frame of the loop's motion graph
    graph: object          # motiongraph.LoopGraph (positions of every frame, d_threshold)
    note: str = ""         # what was done to make the material loop, if anything


def blend_frames(s: PainSettings, fps: float) -> int:
    """Frames of each motion-graph transition's blend (settings.loop_blend_*)."""
    return max(1, int(s.loop_blend_frames), int(round(s.loop_blend_seconds * fps)))


def _attempts(R_al: Motion, first: int, last: int, s: PainSettings, material: str):
    """``(delta, d_threshold, tabu_seconds, note)`` to try in turn: the settings, then
    (a graph without a cycle) the threshold doubled ``GROW_STEPS`` times; a settled tail
    also keeps every posture (delta unbounded) and a tabu window shorter than itself."""
    tabu = motiongraph.TABU_SECONDS
    if material == "settled tail":
        tabu = min(tabu, TAIL_TABU_SHARE * (last - first + 1) / R_al.fps)
    yield s.loop_delta, s.loop_threshold, tabu, ""
    delta = np.inf if material == "settled tail" else s.loop_delta
    threshold = s.loop_threshold if s.loop_threshold is not None else motiongraph.threshold_cap(R_al)
    for _ in range(GROW_STEPS):
        threshold *= 2.0
        yield delta, threshold, tabu, f"transition threshold grown to {threshold:.3g} (the graph had no cycle)"


def _graphs(R_al: Motion, first: int, last: int, s: PainSettings, material: str):
    """``(LoopGraph, options for synthesize_loop, note)`` of each attempt
    (:func:`_attempts`) whose graph has a cycle.  A settled tail need not be still: all
    its frames are material.  Raises ValueError naming ``loop_range`` when the frames
    cannot be looped at all."""
    speed = np.inf if material == "settled tail" else None
    error = "the motion graph has no cycle"
    for delta, threshold, tabu, note in _attempts(R_al, first, last, s, material):
        try:
            graph = motiongraph.loop_graph(R_al, first, last, delta, threshold, speed_threshold=speed,
                                           tabu_seconds=tabu)
        except ValueError as exc:
            if "no cycle" not in str(exc):
                raise ValueError(f"setting 'loop_range': frames {first}..{last} (at {R_al.fps:g} fps) cannot be "
                                 f"looped: {exc}") from None
            error = str(exc)
            continue
        yield graph, {"speed_threshold": speed, "delta": delta, "tabu_seconds": tabu}, note
    raise ValueError(f"setting 'loop_range': frames {first}..{last} (at {R_al.fps:g} fps) cannot be looped: "
                     f"{error}")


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
    """The loop, starting on result frame ``first_frame``, as long as the schedule says,
    on the first graph (:func:`_graphs`) from whose reference posture the walk can start.
    Raises ValueError naming ``loop_range`` when the stretch cannot be looped."""
    s, rg = ctx.settings, ctx.ranges
    n_loop = ctx.schedule.loop_length(first_frame)
    R_al = impact.reaction
    for prepared, options, note in _graphs(R_al, rg.loop_first, rg.loop_last, s, rg.loop_material):
        exit_frame = int(prepared.graph.frames[-1])
        loop, loop_rep = motiongraph.synthesize_loop(
            R_al, n_loop, first=rg.loop_first, last=rg.loop_last, seed=s.seed,
            d_threshold=prepared.graph.d_threshold, blend_frames=blend_frames(s, ctx.fps), end_frame=exit_frame,
            prepared=prepared, **options)
        frames = np.asarray(loop_rep.frames, dtype=np.int64)
        if frames[0] == rg.loop_reference:
            sources = _transition_sources(frames, loop_rep.blend_frames)
            return HurtLoop(StagePart("hurt_loop", loop, sources), frames, loop_rep, exit_frame, prepared, note)
    raise AssertionError("unreachable: _graphs raises when it runs out")
