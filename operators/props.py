"""``Object.painanim``: the pain settings an armature carries in the .blend file.

One PropertyGroup per armature object mirrors ``painanim.settings.PainSettings`` in
Blender's terms: clips are actions, ranges are scene frames of those actions, times are
seconds, lengths are metres (the armature's space).  ``to_pain_settings`` converts it.
The last bake's stage ranges and quality figures are stored here too, for the panel.
"""

from __future__ import annotations

import json

import bpy
from bpy.props import (
    BoolProperty,
    CollectionProperty,
    EnumProperty,
    FloatProperty,
    FloatVectorProperty,
    IntProperty,
    PointerProperty,
    StringProperty,
)

CURVE_ITEMS = (
    ("ease_in_out", "Ease In Ease Out", "Slow out of the first clip and slow into the second"),
    ("linear", "Linear", "Constant blend speed"),
    ("sine", "Sine", "Fast start, slow end"),
    ("parabolic", "Parabolic", "Slow start, fast end"),
)
HAND_ITEMS = (
    ("right", "Right", "The right hand reaches for the impact point (as in the paper)"),
    ("left", "Left", "The left hand reaches for the impact point"),
    ("auto", "Automatic", "The hand nearer to the impact point reaches"),
)
ALIGN_ITEMS = (
    ("ground", "Ground + Heading", "Align on the ground plane and turn to the same heading"),
    ("xyz", "Full Translation", "Translate so the roots coincide in all three axes (the paper's rule)"),
    ("none", "None", "Do not move the second clip"),
)
OUTPUT_ITEMS = (
    ("NLA", "NLA Stages", "One NLA track per stage, named 'PainAnim: <stage>'"),
    ("FLATTEN", "Single Action", "Bake the whole timeline into one action on one track"),
)


def _animates_this_armature(self, action):
    """Offer only actions that animate this armature's bones."""
    from .readback import animates_bones

    ob = self.id_data
    return ob is not None and ob.type == "ARMATURE" and animates_bones(action, ob.data.bones.keys())


class PAINANIM_PG_stage(bpy.types.PropertyGroup):
    """One stage of the last bake: its name and frame range."""

    name: StringProperty(name="Stage")
    frame_start: IntProperty(name="Start")
    frame_end: IntProperty(name="End")


class PAINANIM_PG_settings(bpy.types.PropertyGroup):
    """PainAnim settings of one armature"""

    # -- clips --------------------------------------------------------------------------
    walk_action: PointerProperty(
        name="Walk", type=bpy.types.Action, poll=_animates_this_armature,
        description="Action with the walk the character is in before and after the hit")
    reaction_action: PointerProperty(
        name="Reaction", type=bpy.types.Action, poll=_animates_this_armature,
        description="Action with the impact and recovery (e.g. the boxing hit, fall and get-up)")
    use_reaction_range: BoolProperty(
        name="Reaction Range", default=False,
        description="Use only the given frames of the reaction action (off: found automatically from the hit)")
    reaction_start: IntProperty(
        name="Start", default=1, min=-1048574, max=1048574,
        description="First frame of the reaction action to use (the hit)")
    reaction_end: IntProperty(
        name="End", default=250, min=-1048574, max=1048574,
        description="Last frame of the reaction action to use")
    use_loop_range: BoolProperty(
        name="Loop Range", default=False,
        description="Loop the given frames of the reaction (off: the longest stretch where the root barely moves)")
    loop_start: IntProperty(name="Loop Start", default=1, min=-1048574, max=1048574,
                            description="First frame of the reaction action's stationary stretch to loop")
    loop_end: IntProperty(name="Loop End", default=100, min=-1048574, max=1048574,
                          description="Last frame of the reaction action's stationary stretch to loop")
    use_walk_range: BoolProperty(
        name="Walk Range", default=False,
        description="Use only the given frames of the walk action (off: its longest steady walking stretch)")
    walk_start: IntProperty(name="Walk Start", default=1, min=-1048574, max=1048574,
                            description="First frame of the walk action to use")
    walk_end: IntProperty(name="Walk End", default=250, min=-1048574, max=1048574,
                          description="Last frame of the walk action to use")
    frame_start: IntProperty(
        name="Start Frame", default=1, min=-1048574, max=1048574,
        description="Scene frame where the baked timeline starts")

    # -- impact ------------------------------------------------------------------------
    impact_bone: StringProperty(
        name="Impact Bone", default="",
        description="Bone that was hit (empty: the head, found by its name)")
    use_impact_point: BoolProperty(
        name="Custom Point", default=False,
        description="Use the point below (off: the rear surface of the head, as in the paper)")
    impact_point: FloatVectorProperty(
        name="Impact Point", size=3, subtype="TRANSLATION", unit="LENGTH", default=(0.0, 0.0, 0.0),
        soft_min=-1.0, soft_max=1.0,
        description="Point of impact in the impact bone's rest frame (armature axes, relative to the bone's head); "
                    "set it from the 3D cursor with Set Impact from Cursor")
    use_head_radius: BoolProperty(name="Custom Head Radius", default=False,
                                  description="Use the head radius below (off: from the head bone's length)")
    head_radius: FloatProperty(
        name="Head Radius", default=0.1, min=0.01, max=1.0, unit="LENGTH",
        description="Radius of the head, where the rear-surface impact point lies (metres)")
    hand: EnumProperty(name="Hand", items=HAND_ITEMS, default="right",
                       description="Which hand reaches for the impact point")

    # -- pain and timing ------------------------------------------------------------------
    pain_strength: FloatProperty(
        name="Pain", default=1.0, min=0.01, soft_max=5.0, max=100.0,
        description="Pain right after the impact, P0 (the thresholds below are on the same scale)")
    pain_decay: FloatProperty(
        name="Decay", default=8.0, min=0.05, soft_max=30.0, max=600.0, unit="TIME_ABSOLUTE",
        description="Time constant tau of the pain's decay P(t) = P0 exp(-t / tau), in seconds")
    theta_lower: FloatProperty(
        name="Lower Body Threshold", default=0.4, min=0.001, max=100.0, soft_max=1.0,
        description="When the pain falls below this, the legs start walking while the upper body still hurts")
    theta_upper: FloatProperty(
        name="Upper Body Threshold", default=0.2, min=0.001, max=100.0, soft_max=1.0,
        description="When the pain falls below this, the upper body walks again and the hand lets go")
    use_stationary_time: BoolProperty(
        name="Fixed Loop Time", default=False,
        description="Hold the hurt loop for a fixed time instead of until the pain reaches the lower threshold")
    stationary_seconds: FloatProperty(
        name="Loop Time", default=4.0, min=0.1, max=3600.0, soft_max=60.0, unit="TIME_ABSOLUTE",
        description="How long the character stays in the hurt loop, in seconds")
    min_loop_seconds: FloatProperty(
        name="Shortest Loop", default=1.0, min=0.0, max=600.0, soft_max=10.0, unit="TIME_ABSOLUTE",
        description="Shortest hurt loop when its length comes from the pain, in seconds")
    min_lower_return_seconds: FloatProperty(
        name="Shortest Limp", default=1.0, min=0.0, max=600.0, soft_max=10.0, unit="TIME_ABSOLUTE",
        description="Shortest time the legs walk while the upper body still hurts, in seconds")
    final_walk_seconds: FloatProperty(
        name="Final Walk", default=2.0, min=0.0, max=600.0, soft_max=10.0, unit="TIME_ABSOLUTE",
        description="Plain walk at the end, after the hand has let go, in seconds")
    approach_seconds: FloatProperty(
        name="Approach", default=1.5, min=0.0, max=600.0, soft_max=10.0, unit="TIME_ABSOLUTE",
        description="Walking before the hit, in seconds")
    walk_restart_seconds: FloatProperty(
        name="Walk Restart", default=1.5, min=0.0, max=60.0, soft_max=5.0, unit="TIME_ABSOLUTE",
        description="How slowly the walk starts again: time for its speed to ramp up to full, in seconds")

    # -- blending -------------------------------------------------------------------------
    blend_curve: EnumProperty(name="Curve", items=CURVE_ITEMS, default="ease_in_out",
                              description="Interpolation curve of the clip blends")
    blend_seconds: FloatProperty(
        name="Blend", default=0.3, min=0.0, max=10.0, soft_max=2.0, unit="TIME_ABSOLUTE",
        description="Length of the blend from the walk into the reaction, in seconds")
    return_seconds: FloatProperty(
        name="Return Blend", default=1.0, min=0.0, max=10.0, soft_max=3.0, unit="TIME_ABSOLUTE",
        description="Length of each partial blend back into the walk (legs, then upper body), in seconds")
    align: EnumProperty(name="Alignment", items=ALIGN_ITEMS, default="ground",
                        description="How the clips are aligned before blending")

    # -- hand -----------------------------------------------------------------------------
    hand_delay_seconds: FloatProperty(
        name="Reach Delay", default=0.15, min=0.0, max=10.0, unit="TIME_ABSOLUTE",
        description="Time from the hit to the start of the reach, in seconds")
    hand_seconds: FloatProperty(
        name="Reach Time", default=0.5, min=0.0, max=10.0, soft_max=2.0, unit="TIME_ABSOLUTE",
        description="Duration of the reach and of the release (t_hand), in seconds")
    hand_curve: EnumProperty(name="Reach Curve", items=CURVE_ITEMS, default="ease_in_out",
                             description="Interpolation curve of the reach and release")
    use_arc: BoolProperty(name="Custom Arc", default=False,
                          description="Use the arc below (off: a fraction of the character's height)")
    arc: FloatVectorProperty(
        name="Arc", size=3, subtype="XYZ_LENGTH", unit="LENGTH", default=(0.12, 0.12, 0.08), min=0.0, soft_max=0.5,
        description="How far the hand swings away from the body on its way: forward, outward, up (lambda, metres)")

    # -- hurt loop --------------------------------------------------------------------------
    use_loop_delta: BoolProperty(name="Custom Delta", default=False,
                                 description="Use the posture limit below (off: automatic)")
    loop_delta: FloatProperty(
        name="Delta", default=1.0, min=0.0, max=1000.0, soft_max=10.0, unit="LENGTH",
        description="Keep only postures within this distance of the reference (summed over joints, metres)")
    use_loop_threshold: BoolProperty(name="Custom Threshold", default=False,
                                     description="Use the transition threshold below (off: automatic)")
    loop_threshold: FloatProperty(
        name="Threshold", default=0.5, min=0.0, max=1000.0, soft_max=10.0, unit="LENGTH",
        description="Motion-graph transitions between postures closer than this (summed over joints, metres)")
    loop_blend_seconds: FloatProperty(
        name="Transition Blend", default=0.2, min=0.0, max=5.0, soft_max=1.0, unit="TIME_ABSOLUTE",
        description="Blend at each motion-graph transition of the hurt loop, in seconds")
    seed: IntProperty(name="Seed", default=0, min=0, description="Random seed of the hurt loop")

    # -- output -----------------------------------------------------------------------------
    output_mode: EnumProperty(name="Output", items=OUTPUT_ITEMS, default="NLA",
                              description="Bake one NLA track per stage, or a single action")
    fit_scene_range: BoolProperty(name="Fit Scene Range", default=True,
                                  description="After a bake, set the scene's start and end frames to the baked "
                                              "result's (off: the end frame only grows to cover it)")

    # -- results of the last bake (read-only for the user) ----------------------------------------
    stages: CollectionProperty(type=PAINANIM_PG_stage, name="Stages",
                               description="Stages of the last bake and their scene frame ranges")
    last_report: StringProperty(name="Last Report", default="", options={"HIDDEN"},
                                description="Quality figures of the last bake (JSON)")

    def report_dict(self) -> dict:
        try:
            return json.loads(self.last_report) if self.last_report else {}
        except ValueError:
            return {}


def to_pain_settings(props, fps: float, *, reaction_frame0: int = None, walk_frame0: int = None):
    """A ``PainSettings`` from the armature's properties.

    ``reaction_frame0`` / ``walk_frame0`` are the scene frames of the clips' frame 0
    (default: the first key of each action), so action frames become clip frames.
    """
    if reaction_frame0 is None:
        reaction_frame0 = int(round(props.reaction_action.frame_range[0])) if props.reaction_action else 0
    if walk_frame0 is None:
        walk_frame0 = int(round(props.walk_action.frame_range[0])) if props.walk_action else 0
    from ..painanim.settings import PainSettings

    s = PainSettings(
        impact_bone=props.impact_bone or "head",
        impact_point=tuple(props.impact_point) if props.use_impact_point else None,
        hand=props.hand,
        reaction_range=((props.reaction_start - reaction_frame0, props.reaction_end - reaction_frame0)
                        if props.use_reaction_range else None),
        loop_range=((props.loop_start - reaction_frame0, props.loop_end - reaction_frame0)
                    if props.use_loop_range else None),
        walk_range=((props.walk_start - walk_frame0, props.walk_end - walk_frame0)
                    if props.use_walk_range else None),
        approach_seconds=props.approach_seconds,
        pain_strength=props.pain_strength,
        pain_decay=props.pain_decay,
        theta_lower=props.theta_lower,
        theta_upper=props.theta_upper,
        stationary_seconds=props.stationary_seconds if props.use_stationary_time else None,
        min_loop_seconds=props.min_loop_seconds,
        min_lower_return_seconds=props.min_lower_return_seconds,
        final_walk_seconds=props.final_walk_seconds,
        loop_blend_seconds=props.loop_blend_seconds,
        head_radius=props.head_radius if props.use_head_radius else None,
        blend_curve=props.blend_curve,
        blend_seconds=props.blend_seconds,
        align=props.align,
        return_seconds=props.return_seconds,
        walk_restart_seconds=props.walk_restart_seconds,
        hand_delay_seconds=props.hand_delay_seconds,
        hand_seconds=props.hand_seconds,
        hand_curve=props.hand_curve,
        arc=tuple(props.arc) if props.use_arc else None,
        loop_delta=props.loop_delta if props.use_loop_delta else None,
        loop_threshold=props.loop_threshold if props.use_loop_threshold else None,
        seed=props.seed,
        fps=fps,
    )
    return s.validate()


classes = (PAINANIM_PG_stage, PAINANIM_PG_settings)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Object.painanim = PointerProperty(type=PAINANIM_PG_settings)


def unregister():
    del bpy.types.Object.painanim
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
