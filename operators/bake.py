"""Baking the pain timeline onto an armature (the worker behind ``painanim.bake_pain``
and the batch command).

Reads the walk and reaction actions back into core Motions on the armature's
skeleton, runs ``painanim.pipeline.make_it_hurt`` and lays the result out as NLA
tracks PainAnim owns, through :mod:`.nla`:

* one track per body stage (``PainAnim: approach`` ... ``PainAnim: return``), stacked
  bottom to top in time order, each strip holding its last pose forward so the next
  stage's track takes over; the strips carry the timeline *before* the hand IK;
* one ``PainAnim: hand`` track on top, keying only the arm joints the IK changed, over
  the reach, hold and release.
Muting a stage's track changes exactly that stage's frames; with every track on, the
evaluated pose is ``make_it_hurt(...).motion``.  ``output="FLATTEN"`` bakes a single
``PainAnim: pain`` track instead.
"""

from __future__ import annotations

import time

import numpy as np

from ..painanim import pipeline
from ..painanim.settings import PainSettings
from . import nla, readback, scene
from .rig import body_rig, rig_from_armature

HAND_TRACK = "hand"


class BakeError(ValueError):
    """A bake that cannot run, with a reason for people."""


def read_clip(ob, action, rig, context):
    """An action on ``ob`` as a core Motion; its first frame and the Motion."""
    if action is None:
        raise BakeError("no action given")
    lo, hi = action.frame_range
    f0, f1 = int(round(lo)), int(round(hi))
    if f1 <= f0:
        raise BakeError(f"action {action.name!r} has fewer than two frames")
    motion = readback.read_motion(ob, action, None, rig=rig, frame_range=(f0, f1), fps=scene.scene_fps(context.scene))
    if not readback.animates_bones(action, rig.keyed_names):
        raise BakeError(f"action {action.name!r} does not animate the bones of {ob.name!r}; import it onto "
                        f"this armature first (Import BVH with Target: Active Armature)")
    return f0, motion


def layers_for(result, output: str = "NLA") -> list:
    """The :class:`nla.Layer` list for a PainResult."""
    if output == "FLATTEN":
        return [nla.Layer("pain", result.motion, 0, result.motion.num_frames - 1)]
    layers = []
    for name, first, last in result.stages:
        if name in pipeline.BODY_STAGES and last >= first:
            layers.append(nla.Layer(name, result.base_motion, first, last))
    hand = [st for st in result.stages if st[0] in pipeline.HAND_STAGES and st[2] >= st[1]]
    if hand and result.hand_joints:
        first = min(st[1] for st in hand)
        last = max(st[2] for st in hand)
        layers.append(nla.Layer(HAND_TRACK, result.motion, first, last, joints=list(result.hand_joints),
                                locations=[], hold=False))
    return layers


def bake_pain(context, ob, walk_action, reaction_action, settings: PainSettings = None, *,
              output: str = "NLA", frame_start: int = 1, reaction_frame0=None, fit_scene_range: bool = True,
              report=print, idle_action=None):
    """Bake the timeline on armature ``ob``; returns the PainResult.

    ``settings`` is a PainSettings in the armature's space (metres, Z up); its
    frame ranges index the reaction action from its first frame.  ``idle_action``
    (optional) is the idle the hurt loop is made from.  ``fit_scene_range``
    sets the scene's start and end frames to the baked result's (otherwise the end
    only grows to cover it).  Raises :class:`BakeError` (nothing changed) when it
    cannot run.
    """
    if ob is None or ob.type != "ARMATURE":
        raise BakeError("the active object must be an armature")
    t0 = time.perf_counter()
    rig = rig_from_armature(ob)
    _, walk = read_clip(ob, walk_action, rig, context)
    _, reaction = read_clip(ob, reaction_action, rig, context)
    try:
        idle = [read_clip(ob, idle_action, rig, context)[1]] if idle_action is not None else []
    except BakeError as exc:
        raise BakeError(f"Idle Clip: {exc}") from None
    rig, (walk, reaction, *idle) = body_rig(ob, rig, [walk, reaction] + idle)  # face, fingers at rest: left out
    t_read = time.perf_counter() - t0
    s = settings or PainSettings(fps=scene.scene_fps(context.scene))
    if s.fps is None or abs(s.fps - scene.scene_fps(context.scene)) > 1e-6:
        # Keys land one per scene frame: bake at the scene's rate.
        s = PainSettings.from_dict(dict(s.to_dict(), fps=scene.scene_fps(context.scene)))
    try:
        result = pipeline.make_it_hurt(walk, reaction, s, idle=idle[0] if idle else None)
    except (ValueError, KeyError) as exc:
        raise BakeError(str(exc)) from exc
    check_finite(result)
    t1 = time.perf_counter()
    nla.write_layers(ob, rig, layers_for(result, output), frame_start=frame_start)
    t2 = time.perf_counter()
    result.report.seconds["bake_read"] = t_read
    result.report.seconds["bake_write"] = t2 - t1
    result.report.seconds["bake_total"] = t2 - t0
    _store(ob, result, frame_start)
    sc = context.scene
    last = frame_start + result.motion.num_frames - 1
    if fit_scene_range:
        sc.frame_start, sc.frame_end = frame_start, last
    elif sc.frame_end < last:
        sc.frame_end = last
    rep = result.report
    report({"INFO"}, f"Baked {len(result.stages)} stages, {result.motion.num_frames:,} frames on {ob.name} "
                     f"(palm error {rep.palm_error_max * 100:.2f} cm, worst pop {rep.worst_pop_ratio:.2f}x, "
                     f"{t2 - t0:.2f} s)")
    return result


def check_finite(result) -> None:
    """BakeError, before anything is written, when the result holds a value that is not a
    finite number: no NaN or inf ever reaches an action (docs/design.md §11)."""
    for what, motion in (("result", result.motion), ("body stages", result.base_motion)):
        for name in ("rotations", "translations"):
            values = getattr(motion, name)
            if not np.all(np.isfinite(values)):
                frame, joint = (int(x) for x in np.argwhere(~np.isfinite(values))[0][:2])
                raise BakeError(f"the bake's {what} has a non-finite {name[:-1]} at frame {frame} on "
                                f"{motion.skeleton.names[joint]!r}; nothing was written")


def _store(ob, result, frame_start: int) -> None:
    props = getattr(ob, "painanim", None)
    if props is None:
        return
    # Show the ranges the bake chose by itself, so ticking a range's box starts from them
    # (clip frames at the scene's rate, from each action's first key).
    rep = result.report
    for flag, first, last, key, action in (
            ("use_walk_range", "walk_start", "walk_end", "walk_range", props.walk_action),
            ("use_reaction_range", "reaction_start", "reaction_end", "reaction_range", props.reaction_action),
            ("use_loop_range", "loop_start", "loop_end", "loop_range", props.reaction_action)):
        chosen = getattr(rep, key)
        if not getattr(props, flag) and chosen is not None and action is not None:
            f0 = int(round(action.frame_range[0]))
            setattr(props, first, f0 + int(chosen[0]))
            setattr(props, last, f0 + int(chosen[1]))
    props.stages.clear()
    for name, first, last in result.stages:
        item = props.stages.add()
        item.name = name
        item.frame_start = frame_start + first
        item.frame_end = frame_start + last
    props.last_report = result.report.to_json()


def report_json(result) -> dict:
    """The result's report as JSON data."""
    return result.report.to_dict()
