"""The whole pain timeline (paper §5 and §9): ``make_it_hurt(walk, reaction, settings)``.

One module per stage, in time order (stage names are what scripts and the NLA see;
docs/design.md §9 has the rules):

``approach``      (:mod:`.approach`) the walk;
``impact``        (:mod:`.impact`) a blend from the walk into the reaction clip at the
                  hit, then the reaction (stagger, fall, ...) up to the stationary stretch;
``hurt_loop``     (:mod:`.hurt_loop`) a motion-graph loop over the stationary stretch
                  while the pain is above ``theta_lower``;
``recovery``      (:mod:`.recovery`) the rest of the reaction clip (getting up);
``lower_return``  (:mod:`.lower_return`) the lower body partial-blends into the walk,
                  which restarts slowly (:mod:`.walk_off`), while the upper body stays hurt;
``return``        (:mod:`.return_`) the upper body blends into the walk too; then the
                  plain walk;
``hand_reach``, ``hand_hold``, ``hand_release`` (:mod:`.hand`) the palm to the impact
                  point after the hit, held, let go when the upper body returns.

:mod:`.schedule` holds the pain model and every frame count; :mod:`.ranges` chooses the
clips' parts; :mod:`.quality` measures the result (the report's figures).  All of it is
numpy on one skeleton: if the two clips' skeletons differ, the walk is retargeted onto
the reaction's (or the other way, ``settings.skeleton``).  Nothing is mutated.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from ..motion import Motion, concat
from ..report import PainReport
from ..settings import PainSettings
from . import approach, context, feet, hand, hurt_loop, impact, lower_return, posture, recovery, return_, walk_off
from . import idle as idle_loop
from .context import Stage
from .hand import ArmWindows, HandPlan
from .quality import POP_LIMIT, Pops, quality_figures, transition_list
from .ranges import detect_hit
from .report import build_report
from .schedule import pain_curve, pain_times
from .sources import REACTION_A, REACTION_B, WALK_A, WALK_B, SourceFrames
from .walk import walking_range

__all__ = ["PainSettings", "PainResult", "PainReport", "make_it_hurt", "pain_curve", "pain_times", "detect_hit",
           "walking_range", "quality_figures", "transition_list", "BODY_STAGES", "HAND_STAGES", "POP_LIMIT",
           "SourceFrames", "Stage", "WALK_A", "WALK_B", "REACTION_A", "REACTION_B"]

BODY_STAGES = ("approach", "impact", "hurt_loop", "recovery", "lower_return", "return")
HAND_STAGES = ("hand_reach", "hand_hold", "hand_release")


@dataclass
class PainResult:
    """What ``make_it_hurt`` returns.

    motion       the whole result (hand IK applied), on one skeleton, at ``settings.fps``
    stages       list of :class:`Stage` ``(name, first, last)``: result frames, inclusive, in time order
                 (body stages partition the frames; hand stages overlap them)
    report       :class:`PainReport`: what was chosen automatically, the quality figures
    base_motion  the same timeline before the hand IK (what the body stages show)
    hand_joints  joints whose rotations the hand IK changes (upper arm, forearm, the hand laid on the head)
    walk_aligned the walk as it plays from the first frame of ``lower_return`` on
                 (aligned, slow restart, looped if needed)
    loop_frames  reaction frame (at the output rate) of every hurt-loop frame
    extras       ``source_frames`` ``(F, 4)`` (:meth:`SourceFrames.array`); ``walk`` and
                 ``reaction``: both clips as prepared (same skeleton, output rate,
                 unaligned); ``loop_report``; ``reach`` (the ``reach.HandReach``)
    """

    motion: Motion
    stages: list
    report: PainReport
    base_motion: Motion = None
    hand_joints: tuple = ()
    walk_aligned: Motion = None
    loop_frames: np.ndarray = None
    extras: dict = field(default_factory=dict)

    def stage(self, name: str) -> tuple:
        """``(name, first, last)`` of the stage called ``name`` (KeyError if absent)."""
        for s in self.stages:
            if s[0] == name:
                return s
        raise KeyError(f"no stage {name!r}")


class _Clock(dict):
    """Seconds spent per step (the report's ``seconds``)."""

    @contextmanager
    def __call__(self, name):
        t0 = time.perf_counter()
        yield
        self[name] = self.get(name, 0.0) + time.perf_counter() - t0


def _body_stages(parts) -> list:
    """``(name, first, last)`` of each part, one after another."""
    out, cur = [], 0
    for part in parts:
        out.append(Stage(part.name, cur, cur + part.num_frames - 1))
        cur += part.num_frames
    return out


def _hand_stages(profile) -> list:
    return [Stage(name, int(first), int(stop) - 1)
            for name, (first, stop) in zip(HAND_STAGES, (profile.reach, profile.hold, profile.release))]


def make_it_hurt(walk: Motion, reaction: Motion, settings: PainSettings = None, idle: Motion = None) -> PainResult:
    """The whole pain timeline from a walk and an impact/recovery clip (see module doc).

    ``walk`` and ``reaction`` must be in the same space (up axis and unit); their
    skeletons may differ (one is retargeted).  ``idle``, an optional standing or hurting
    idle clip in that space on any skeleton, is the hurt loop's material instead of the
    reaction's still stretch (:mod:`.idle`; ``settings.idle_range`` picks its frames; the
    reaction in ``extras`` then goes on with the idle's frames).  Frame ranges in
    ``settings`` index each clip at its own frame rate.  Raises ValueError naming the setting when one is bad or
    does not fit the clips.  Inputs are not mutated.
    """
    clock = _Clock()
    t_start = time.perf_counter()
    s = (settings or PainSettings()).validate()
    with clock("prepare"):
        prepared = context.same_space(walk, reaction, s)
    s.check_result_budget(prepared[2])   # the frame budget, now that the output rate is known
    with clock("ranges"):
        ctx = context.prepare(walk, reaction, s, prepared)
        ctx = idle_loop.attach(ctx, idle) if idle is not None else ctx
    sch = ctx.schedule
    with clock("impact"):
        app = approach.build(ctx)
        imp = impact.build(ctx, app)
    loop_first = app.part.num_frames + imp.part.num_frames
    with clock("hurt_loop"):
        loop = (idle_loop if ctx.idle is not None else hurt_loop).build(ctx, imp, loop_first)
    with clock("recovery"):
        rec = recovery.build(ctx, imp, loop)
        hurt = [app.part, imp.part, loop.part, rec.part]
        lower_first = sum(p.num_frames for p in hurt)
        last_two = concat([p.motion.frames(-2) for p in hurt if p.motion is not None][-2:]).frames(-2)
    with clock("return"):
        off = walk_off.prepare(ctx, last_two, sch.lower_length(lower_first), rec.last_source)
        parts = hurt + [lower_return.build(ctx, off), return_.build(ctx, off)]
    base = concat([p.motion for p in parts if p.motion is not None], imp.part.motion)
    sources = SourceFrames.concat(p.sources for p in parts)
    stages = _body_stages(parts)
    with clock("posture"):
        base = posture.hunch(ctx, base, lower_first, lower_first + off.lower_frames)
    with clock("feet"):
        base = feet.build(ctx, base, sources, stages)
    with clock("hand"):
        release_at = lower_first + off.lower_frames
        plan = HandPlan(reach_start=max(0, min(sch.approach + sch.hand_delay, release_at - sch.hand)),
                        t_reach=sch.hand, release_at=release_at, t_release=sch.hand, max_release=sch.full_return)
        pops = Pops(ctx.walk, ctx.reaction, sources, s, ctx.fps)
        windows = ArmWindows(stages, loop.frames, loop_first, sources, s, ctx.fps, pops, base.num_frames)
        struck = ctx.ranges.event.from_side if ctx.ranges.event is not None else None
        arm = hand.build(base, s, plan, windows, pops, struck, (ctx.walk, ctx.reaction))
    final = arm.reach.motion.replace(name="pain")
    stages += _hand_stages(arm.profile)
    order = BODY_STAGES + HAND_STAGES
    stages.sort(key=lambda st: (st[1], order.index(st[0])))
    with clock("quality"):
        done = release_at + max(sch.upper_blend, arm.profile.release[1] - arm.profile.release[0])
        figures = quality_figures(final, stages, sources, ctx.walk, ctx.reaction, s, ctx.fps,
                                  loop_frames=loop.frames, walk_aligned=off.walk, full_return=done, reach=arm.reach,
                                  hand_info={"bone": arm.bone, "point": arm.point}, pop_table=pops,
                                  reaction_world=ctx.reaction_world)
    clock["total"] = time.perf_counter() - t_start
    changed = np.nonzero(np.any(np.abs(final.rotations - base.rotations) > 0, axis=(0, 2)))[0]
    hand_joints = tuple(int(j) for j in changed)
    report = build_report(ctx, loop, rec, arm, figures, stages, final, hand_joints, done, dict(clock))
    return PainResult(final, stages, report, base_motion=base, hand_joints=hand_joints, walk_aligned=off.walk,
                      loop_frames=loop.frames, extras={"source_frames": sources.array(), "walk": ctx.walk,
                                                       "reaction": ctx.reaction, "loop_report": loop.report,
                                                       "reach": arm.reach})
