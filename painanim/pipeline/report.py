"""The :class:`~painanim.report.PainReport` of one ``make_it_hurt`` run."""

from __future__ import annotations

import hashlib

from ..motion import Motion
from ..report import EventSummary, HandOptions, LoopSummary, PainReport, PainSchedule, Transition
from .context import Context
from .hand import Hand
from .hurt_loop import HurtLoop
from .ranges import to_fps
from .recovery import Recovery


def _loop_summary(ctx: Context, loop: HurtLoop, rec: Recovery) -> LoopSummary:
    r = loop.report
    return LoopSummary(nodes=r.nodes, edges=r.edges, transitions_used=r.transitions_used,
                       worst_transition_cost=r.worst_transition_cost, d_threshold=r.d_threshold, delta=r.delta,
                       frames=int(loop.part.num_frames), reference_frame=r.reference_frame,
                       end_frame=int(loop.frames[-1]), exit_frame=loop.exit_frame, end_distance=r.end_distance,
                       recovery_from=rec.first_source, recovery_join_frames=int(rec.join_frames),
                       tabu_violations=r.tabu_violations, seed=ctx.settings.seed,
                       frames_sha1=hashlib.sha1(loop.frames.tobytes()).hexdigest())


def _schedule(ctx: Context) -> PainSchedule:
    s, sch = ctx.settings, ctx.schedule
    return PainSchedule(P0=s.pain_strength, tau=s.pain_decay, theta_lower=s.theta_lower, theta_upper=s.theta_upper,
                        t_lower=sch.t_lower, t_upper=sch.t_upper, hit_result_frame=sch.approach,
                        lower_frame=int(sch.lower_frame), upper_frame=int(sch.upper_frame))


def _loop_source(ctx: Context) -> str:
    """Where the hurt loop's material comes from, for the artist: the idle clip by name
    or the reaction's stretch, with the span in seconds of that clip."""
    rg, fps, mat = ctx.ranges, ctx.fps, ctx.idle
    if mat is not None:
        a = mat.source_first
        b = a + mat.last - mat.first
        return f"idle clip {mat.name!r}, {a / fps:.2f}-{b / fps:.2f} s of it"
    what = "the given loop range" if rg.loop_material == "given" else f"its {rg.loop_material}"
    return f"the reaction clip, {what}, {rg.loop_first / fps:.2f}-{rg.loop_last / fps:.2f} s"


def build_report(ctx: Context, loop: HurtLoop, rec: Recovery, arm: Hand, figures: dict, stages, final: Motion,
                 hand_joints, full_return: int, seconds: dict) -> PainReport:
    """The report: the ranges chosen, the quality figures, the hand, the stages."""
    rg, fps = ctx.ranges, ctx.fps
    figures = dict(figures)
    figures["transitions"] = [Transition(**t) for t in figures["transitions"]]
    def summary(ev):
        return EventSummary(ev.kind, ev.first, ev.last, ev.peak, ev.strength, ev.direction, ev.from_side, ev.posture)

    event = None if rg.event is None else summary(rg.event)
    return PainReport(
        fps=fps, settings=ctx.settings.to_dict(), seconds=seconds,
        reaction_range=[rg.reaction_first, rg.reaction_last], loop_range=[rg.loop_first, rg.loop_last],
        walk_range=[rg.walk_first, rg.walk_last], walk_start=rg.walk_start, hit_frame=rg.reaction_first,
        hit_seconds=rg.reaction_first / fps, hit_source_frame=to_fps(rg.reaction_first, fps, ctx.reaction_source_fps),
        loop_reference_frame=rg.loop_reference, walk_cycle=None if rg.walk_cycle is None else list(rg.walk_cycle),
        hand=arm.reach.side, hand_joints=[final.skeleton.names[j] for j in hand_joints],
        hand_options=HandOptions(**arm.options), impact_bone=final.skeleton.names[arm.bone],
        impact_point=arm.point.tolist(), palm_point=arm.contact.tolist(), stages=[list(st) for st in stages],
        stage_seconds={st[0]: (st[2] - st[1] + 1) / fps for st in stages}, frames=final.num_frames,
        full_return_frame=int(full_return), pain=_schedule(ctx), loop=_loop_summary(ctx, loop, rec),
        event=event, event_reason=rg.event_reason, events=[summary(e) for e in rg.events],
        loop_material=rg.loop_material, loop_source=_loop_source(ctx), loop_note=loop.note,
        impact_side=arm.impact_side, impact_side_reason=arm.impact_reason, unit=final.unit,
        figure_height=float(final.figure_height()), **figures)
