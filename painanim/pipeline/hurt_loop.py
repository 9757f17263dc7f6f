"""Stage ``hurt_loop``: a motion-graph loop over the reaction's stationary stretch while
the pain is above ``theta_lower`` (docs/design.md §5, §9).

The loop starts on the reaction frame after the impact stage's last one (its reference
posture); its random walk aims at the last frame of its motion graph (the latest posture
it can reach, so the recovery replays as little of the stationary stretch as the graph
allows) and ends on a natural run.  The walk is then varied (:func:`motiongraph.vary`:
timing 0.9-1.1x and a slow rocking of the trunk, seeded by ``settings.seed``, faded out
at both ends), so a long loop over a short stretch shows no window twice; its first and
last frames, and so its joins, are the walk's own.  Nothing assumes the loop is standing.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .. import motiongraph, quality
from ..motion import Motion
from ..motiongraph import variation
from ..settings import PainSettings
from .context import Context, StagePart
from .impact import Impact
from .memo import Memo
from .sources import SourceFrames

GROW_STEPS = 4         # a graph without a cycle: its threshold doubles at most this many times
TAIL_TABU_SHARE = 0.45  # a settled tail's tabu window: at most this share of its length
VARY_TRIES = 6          # random streams of the variation tried until one shows no window twice


@dataclass(frozen=True)
class HurtLoop:
    part: StagePart
    frames: np.ndarray     # (n,) int: the reaction frame every loop frame shows (nearest, once varied)
    report: object         # motiongraph.LoopReport
    exit_frame: int        # the last source frame of the loop's motion graph
    graph: object          # motiongraph.LoopGraph (positions of every frame, d_threshold)
    note: str = ""         # what was done to make the material loop, if anything


def blend_frames(s: PainSettings, fps: float) -> int:
    """Frames of each motion-graph transition's blend (settings.loop_blend_*)."""
    return max(1, int(s.loop_blend_frames), int(round(s.loop_blend_seconds * fps)))


class Attempt(NamedTuple):
    """One try at a loop's motion graph (:func:`loop_graphs`): material from ``first`` to
    the range's last frame, the posture and ground-speed limits (None: the defaults),
    the transition threshold (None: automatic), the tabu window in seconds, and what
    the report says of it (empty: as set)."""

    first: int
    delta: float | None
    speed_threshold: float | None
    threshold: float | None
    tabu_seconds: float
    note: str = ""

    def options(self) -> dict:
        """The keywords :func:`motiongraph.synthesize_loop` takes of it."""
        return {"speed_threshold": self.speed_threshold, "delta": self.delta, "tabu_seconds": self.tabu_seconds}


def growing(attempt: Attempt, motion: Motion, note: str, **grown):
    """``attempt``, then ``GROW_STEPS`` more with its threshold (or, when automatic,
    ``motiongraph.threshold_cap(motion)``, computed only if asked for) doubled each
    time, noted ``note.format(threshold)`` and with the fields ``grown`` replaced."""
    yield attempt
    threshold = attempt.threshold if attempt.threshold is not None else motiongraph.threshold_cap(motion)
    for _ in range(GROW_STEPS):
        threshold *= 2.0
        yield attempt._replace(threshold=threshold, note=note.format(threshold), **grown)


def loop_graphs(motion: Motion, last: int, attempts, errors: tuple, world=None):
    """``(LoopGraph, Attempt)`` of each of ``attempts`` (:class:`Attempt`, material up to
    frame ``last`` of ``motion``) whose graph has a cycle, in turn.  ``errors`` =
    ``(during, after)``: raises ``ValueError(during(attempt, error))`` when a graph
    cannot be made for another reason than having no cycle, and
    ``ValueError(after(error))`` when the attempts run out.  ``world`` may pass
    ``motion.forward_kinematics()`` (else computed once for every attempt).  Does not
    mutate its inputs."""
    world = world if world is not None else motion.forward_kinematics()
    error = "the motion graph has no cycle"
    for a in attempts:
        try:
            graph = motiongraph.loop_graph(motion, a.first, last, a.delta, a.threshold,
                                           speed_threshold=a.speed_threshold, tabu_seconds=a.tabu_seconds,
                                           world=world)
        except ValueError as exc:
            if "no cycle" not in str(exc):
                raise ValueError(errors[0](a, exc)) from None
            error = str(exc)
            continue
        yield graph, a
    raise ValueError(errors[1](error))


def _attempts(R_al: Motion, first: int, last: int, s: PainSettings, material: str, reference: int):
    """The :class:`Attempt` to try in turn while the graph has no cycle: the settings;
    the threshold doubled ``GROW_STEPS`` times; then (the material too short or too
    varied for its tabu window) every frame from the ``reference`` to ``last`` as
    material, postures and speeds unbounded, with a tabu window of ``TAIL_TABU_SHARE``
    of its length, at the threshold and doubled again.  A settled tail is that material
    from the start."""
    fps = R_al.fps
    tail = material == "settled tail"
    tabu = motiongraph.TABU_SECONDS
    if tail:
        tabu = min(tabu, TAIL_TABU_SHARE * (last - first + 1) / fps)
    unbounded = {"delta": np.inf, "speed_threshold": np.inf}
    yield from growing(Attempt(first, s.loop_delta, np.inf if tail else None, s.loop_threshold, tabu), R_al,
                       "transition threshold grown to {:.3g} (the graph had no cycle)", **(unbounded if tail else {}))
    if tail:
        return
    short = min(tabu, TAIL_TABU_SHARE * (last - reference + 1) / fps)
    every = (f"the graph had no cycle: every frame of {reference}..{last} (at {fps:g} fps) used as material, "
             f"tabu window {short:.2g} s")
    cap = s.loop_threshold if s.loop_threshold is not None else motiongraph.threshold_cap(R_al)
    yield from growing(Attempt(reference, np.inf, np.inf, cap, short, every), R_al, every + ", threshold {:.3g}")


def _graphs(R_al: Motion, first: int, last: int, s: PainSettings, material: str, reference: int):
    """:func:`loop_graphs` of :func:`_attempts`; the errors name ``loop_range``."""
    where = f"(at {R_al.fps:g} fps) cannot be looped"
    errors = (lambda a, exc: f"setting 'loop_range': frames {a.first}..{last} {where}: {exc}",
              lambda error: f"setting 'loop_range': frames {first}..{last} {where}: {error}")
    return loop_graphs(R_al, last, _attempts(R_al, first, last, s, material, reference), errors)


def jumps(frames) -> np.ndarray:
    """Loop frames ``k`` that follow a transition: the step from frame ``k - 1`` is not a
    natural one (a varied loop plays at 0.9-1.1x, so its natural steps are 0, 1 or 2
    source frames; a transition skips ahead at least ``motiongraph.MIN_GAP_SECONDS``)."""
    step = np.diff(np.asarray(frames, dtype=np.int64))
    return np.nonzero((step < 0) | (step > NATURAL_STEP))[0] + 1


NATURAL_STEP = 2        # the longest natural step of a varied loop, in source frames


def _transition_sources(frames: np.ndarray, blend: int) -> SourceFrames:
    """Sources of the loop's frames: inside a transition's blend the pose mixes the old
    run's continuation in."""
    n = len(frames)
    sources = SourceFrames.empty(n)
    sources.reaction[:] = frames
    for j in jumps(frames):
        m = np.arange(j, min(j + blend, n))
        sources.reaction_in[m] = frames[j - 1] + 1 + (m - j)
    return sources


class _Measured(NamedTuple):
    """What :func:`painanim.quality.loop_repeats` reads of a clip."""

    motion: Motion
    world: tuple
    pos: np.ndarray


def vary(loop: Motion, frames: np.ndarray, seed: int, blend: int) -> tuple:
    """``(varied loop, (shown, other))`` (:func:`_shown`): :func:`motiongraph.vary`
    of the walk ``loop`` (source ``frames``), its timing steady on whole frames from the
    frame before each transition to the end of its blend (so the jump plays as it was
    blended), on the
    first of ``VARY_TRIES`` random streams of ``seed`` whose loop shows no window twice
    (:func:`painanim.quality.loop_repeats`), else the one with the fewest.  Does not
    mutate its inputs."""
    n, fps = loop.num_frames, loop.fps
    steady = variation.steady_weights(n, fps, jumps(frames), 1, blend)
    u = loop.figure_height() / motiongraph.repeat.REFERENCE_HEIGHT_M
    best = None
    for stream in range(1, VARY_TRIES + 1):
        varied, at = motiongraph.vary(loop, (seed, stream), steady=steady)
        world = varied.forward_kinematics()
        repeats = quality.loop_repeats(_Measured(varied, world, world[0]), 0, n - 1, u)[0]
        if best is None or repeats < best[0]:
            best = (repeats, varied, at)
        if repeats == 0:
            break
    return best[1], _shown(frames, best[2])


def _shown(frames: np.ndarray, at: np.ndarray) -> tuple:
    """``((n,), (n,))`` float: the source frame a loop played at positions ``at`` shows
    (between two frames of a natural run: a fractional frame), and, where it falls
    between the two sides of a transition, the other side's frame (else NaN)."""
    lo = np.floor(at).astype(np.int64)
    hi = np.minimum(lo + 1, len(frames) - 1)
    near = np.rint(at).astype(np.int64)
    natural = (frames[hi] == frames[lo] + 1) | (at == lo)
    shown = np.where(natural, frames[lo] + (at - lo), frames[near].astype(float))
    other = np.where(natural, np.nan, frames[np.where(near == lo, hi, lo)].astype(float))
    return shown, other


CACHE = Memo()     # the last few loops, for re-bakes that change other settings (pipeline.memo)


def build(ctx: Context, impact: Impact, first_frame: int) -> HurtLoop:
    """The loop, starting on result frame ``first_frame``, as long as the schedule says,
    on the first graph (:func:`_graphs`) from whose reference posture the walk can start;
    a copy of the one a bake before made when the aligned reaction clip, the loop's
    length, the rate, the ranges and the settings it reads are the same (``CACHE``).
    Raises ValueError naming ``loop_range`` when the stretch cannot be looped."""
    n_loop = ctx.schedule.loop_length(first_frame)
    return CACHE.call(_build, impact.reaction, (n_loop, ctx.fps), (ctx.settings, ctx.ranges))


def _build(R_al: Motion, n_loop: int, fps: float, s: PainSettings, rg) -> HurtLoop:
    """:func:`build` of ``n_loop`` frames over ``R_al`` (the aligned reaction) with the
    settings ``s`` and the ranges ``rg``, at ``fps``."""
    graphs = _graphs(R_al, rg.loop_first, rg.loop_last, s, rg.loop_material, rg.loop_reference)
    for prepared, attempt in graphs:
        exit_frame = int(prepared.graph.frames[-1])
        loop, loop_rep = motiongraph.synthesize_loop(
            R_al, n_loop, first=attempt.first, last=rg.loop_last, seed=s.seed,
            d_threshold=prepared.graph.d_threshold, blend_frames=blend_frames(s, fps), end_frame=exit_frame,
            prepared=prepared, **attempt.options())
        frames = np.asarray(loop_rep.frames, dtype=np.int64)
        if frames[0] == rg.loop_reference:
            loop, (shown, other) = vary(loop, frames, s.seed, loop_rep.blend_frames)
            frames = np.rint(shown).astype(np.int64)
            sources = _transition_sources(frames, loop_rep.blend_frames)
            sources.reaction[:] = shown
            sources.reaction_in[:] = np.where(np.isnan(other), sources.reaction_in, other)
            return HurtLoop(StagePart("hurt_loop", loop, sources), frames, loop_rep, exit_frame, prepared,
                            attempt.note)
    raise AssertionError("unreachable: _graphs raises when it runs out")
