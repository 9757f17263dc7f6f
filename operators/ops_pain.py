"""PainAnim's operators (thin: gather settings, call the core, hand arrays to .keys and .nla)."""

from __future__ import annotations

import bpy
from bpy.props import EnumProperty, FloatProperty, IntProperty, StringProperty

from . import bake, keys, markers, nla, props, scene
from .rig import rig_from_armature

REGION_ITEMS = (
    ("right_arm", "Right Arm", "Clavicle to fingertips of the right arm"),
    ("left_arm", "Left Arm", "Clavicle to fingertips of the left arm"),
    ("head_neck", "Head and Neck", "Neck and head"),
    ("spine", "Spine", "Spine and chest"),
    ("upper", "Upper Body", "Everything above the pelvis"),
    ("lower", "Lower Body", "Pelvis, root and legs"),
    ("left_leg", "Left Leg", "Thigh to toes of the left leg"),
    ("right_leg", "Right Leg", "Thigh to toes of the right leg"),
)


def _armature(context):
    ob = context.active_object
    return ob if ob is not None and ob.type == "ARMATURE" else None


def _poll_armature(cls, context) -> bool:
    if _armature(context) is None:
        cls.poll_message_set("Select an armature (the active object must be an armature)")
        return False
    if context.mode not in ("OBJECT", "POSE"):
        cls.poll_message_set("Switch to Object or Pose mode")
        return False
    return True


def _fail(op, exc) -> set:
    op.report({"ERROR"}, str(exc))
    return {"CANCELLED"}


class PAINANIM_OT_bake_pain(bpy.types.Operator):
    """Bake the whole pain timeline (walk, impact, hurt loop, recovery, return) to NLA tracks"""

    bl_idname = "painanim.bake_pain"
    bl_label = "Bake Pain"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not _poll_armature(cls, context):
            return False
        p = context.active_object.painanim
        if p.walk_action is None or p.reaction_action is None:
            cls.poll_message_set("Choose a Walk and a Reaction action in the Pain tab's Clips section")
            return False
        return True

    def execute(self, context):
        ob = _armature(context)
        p = ob.painanim
        wm = context.window_manager
        wm.progress_begin(0, 3)
        try:
            settings = props.to_pain_settings(p, scene.scene_fps(context.scene))
            wm.progress_update(1)
            result = bake.bake_pain(context, ob, p.walk_action, p.reaction_action, settings, output=p.output_mode,
                                    frame_start=p.frame_start, fit_scene_range=p.fit_scene_range,
                                    report=self.report, idle_action=p.idle_action)
            markers.mark_stages(context.scene, ob)
            wm.progress_update(3)
        except (bake.BakeError, ValueError) as exc:
            return _fail(self, exc)
        finally:
            wm.progress_end()
        for why in bake_warnings(p, result, scene.scene_fps(context.scene)):
            self.report({"WARNING"}, why)
        return {"FINISHED"}


def bake_warnings(p, result, scene_rate: float) -> list:
    """What a bake with settings ``p`` (an armature's Pain settings) and PainResult
    ``result`` should warn about, as sentences naming the clip: a chosen clip keyed
    for another frame rate than ``scene_rate`` (it bakes slower or faster than real
    time), a reaction in which no hit, push or fall was found.  Reads only."""
    from .bvh_import import rate_warning

    clips = (p.walk_action, p.reaction_action) + ((p.idle_action,) if p.idle_action is not None else ())
    out = [w for w in (rate_warning(a, scene_rate) for a in clips) if w]
    rep = result.report
    if rep.event is None and rep.event_reason.startswith("no hit"):
        out.append(f"{p.reaction_action.name}: no hit, push or fall found in the reaction clip; it plays as it "
                   f"is after the walk (choose a reaction clip, or set its Reaction range)")
    elif _same_clip(p.walk_action, p.reaction_action):
        found = f" (it reacts to a {rep.event.kind} at {rep.event.peak / rep.fps:.1f} s)" if rep.event else ""
        out.append(f"{p.reaction_action.name} is both the Walk and the Reaction clip: a walk holds no real hit"
                   f"{found}; choose a reaction clip")
    return out


def _same_clip(a, b) -> bool:
    """Whether actions ``a`` and ``b`` are one clip: the same action, or imported from
    the same file (the ``painanim_source`` the importer stores)."""
    src = a.get("painanim_source")
    return a == b or (src is not None and src == b.get("painanim_source"))


class PAINANIM_OT_clear_pain(bpy.types.Operator):
    """Remove what PainAnim baked here (its NLA tracks and actions); put back the active action and scene range"""

    bl_idname = "painanim.clear_pain"
    bl_label = "Clear Pain"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if not _poll_armature(cls, context):
            return False
        if not nla.owned_tracks(context.active_object):
            cls.poll_message_set("Nothing baked by PainAnim on this armature")
            return False
        return True

    def execute(self, context):
        ob = _armature(context)
        counts = nla.clear_owned(ob, context.scene)
        markers.clear_markers(context.scene, ob)
        ob.painanim.stages.clear()
        ob.painanim.last_report = ""
        self.report({"INFO"}, f"Removed {counts['tracks']} PainAnim tracks and {counts['actions']} actions")
        return {"FINISHED"}


class _TwoClips:
    action_a: StringProperty(name="Clip A", description="First action (what the blend starts from)")
    action_b: StringProperty(name="Clip B", description="Second action (what the blend goes into)")
    frame_a: IntProperty(name="Frame A", default=0, min=0,
                         description="Frame of clip A where the blend starts, counted from its first key")
    frame_b: IntProperty(name="Frame B", default=0, min=0,
                         description="Frame of clip B where the blend starts, counted from its first key")
    blend_frames: IntProperty(name="Blend Frames", default=10, min=1, max=100000,
                              description="Length of the blend in frames (1 is a cut)")
    curve: EnumProperty(name="Curve", items=props.CURVE_ITEMS, default="ease_in_out",
                        description="Interpolation curve of the blend")
    result_name: StringProperty(name="Result", default="", description="Name of the new action (empty: automatic)")

    def _clips(self, context):
        ob = _armature(context)
        for label, n in (("Clip A", self.action_a), ("Clip B", self.action_b)):
            if not n:
                raise bake.BakeError(f"{label} is empty: choose an action of {ob.name} (the Walk and Reaction "
                                     f"chosen in the Pain tab fill them in)")
            if bpy.data.actions.get(n) is None:
                raise bake.BakeError(f"{label}: no action named {n!r}")
        rig = rig_from_armature(ob)
        (_, a), (_, b) = (bake.read_clip(ob, bpy.data.actions[n], rig, context)
                          for n in (self.action_a, self.action_b))
        return ob, rig, a, b

    def _write(self, context, ob, rig, motion, default_name):
        """The result as a new action on ``ob``, kept by :func:`.nla.keep_action`;
        returns ``(action, what was done)``."""
        action, slot = keys.write_motion(ob, motion, rig, action_name=self.result_name or default_name,
                                         frame_start=context.scene.frame_start, rotation_mode="KEEP", assign=False)
        return action, nla.keep_action(ob, action, slot)

    def fill_from_pain_tab(self, context) -> None:
        """Empty clip fields start from the clips chosen in the Pain tab of the active
        armature: Clip A the Walk, Clip B the Reaction (fields already set are kept)."""
        p = context.active_object.painanim
        for field, act in (("action_a", p.walk_action), ("action_b", p.reaction_action)):
            if not getattr(self, field) and act is not None:
                setattr(self, field, act.name)

    def invoke(self, context, event):
        self.fill_from_pain_tab(context)
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop_search(self, "action_a", bpy.data, "actions")
        layout.prop_search(self, "action_b", bpy.data, "actions")
        for name in self._draw_props:
            layout.prop(self, name)


class PAINANIM_OT_blend_clips(_TwoClips, bpy.types.Operator):
    """Blend two actions into a new one: A, then a blend into B aligned on A, then B"""

    bl_idname = "painanim.blend_clips"
    bl_label = "Blend Clips"
    bl_options = {"REGISTER", "UNDO"}
    _draw_props = ("frame_a", "frame_b", "blend_frames", "curve", "align", "result_name")

    align: EnumProperty(name="Alignment", items=props.ALIGN_ITEMS, default="ground",
                        description="How clip B is moved onto clip A before blending")

    def fill_from_pain_tab(self, context) -> None:
        """As for every two-clip operator, and Frame A left at 0 becomes the frame where
        the blend ends on clip A's last frame: all of A plays, then B from Frame B."""
        _TwoClips.fill_from_pain_tab(self, context)
        a = bpy.data.actions.get(self.action_a)
        if self.frame_a == 0 and a is not None:
            lo, hi = a.frame_range
            self.frame_a = max(0, int(round(hi - lo)) + 1 - self.blend_frames)

    @classmethod
    def poll(cls, context):
        return _poll_armature(cls, context)

    def execute(self, context):
        from ..painanim import blend

        try:
            ob, rig, a, b = self._clips(context)
            out = blend.blend(a, self.frame_a, b, self.frame_b, self.blend_frames, curve=self.curve,
                              align=self.align)
        except (bake.BakeError, ValueError) as exc:
            return _fail(self, exc)
        act, kept = self._write(context, ob, rig, out, f"{self.action_a} > {self.action_b}")
        self.report({"INFO"}, f"Blended {self.action_a} into {self.action_b}: {out.num_frames} frames in {act.name}, "
                              f"{kept}")
        return {"FINISHED"}


class PAINANIM_OT_partial_blend(_TwoClips, bpy.types.Operator):
    """Lay body regions of clip B over clip A, e.g. a waving arm over a walk"""

    bl_idname = "painanim.partial_blend"
    bl_label = "Partial Blend"
    bl_options = {"REGISTER", "UNDO"}
    _draw_props = ("regions", "frame_a", "frame_b", "blend_frames", "curve", "result_name")

    regions: EnumProperty(name="Regions", items=REGION_ITEMS, options={"ENUM_FLAG"}, default={"right_arm"},
                          description="Body regions taken from clip B")

    @classmethod
    def poll(cls, context):
        return _poll_armature(cls, context)

    def execute(self, context):
        import numpy as np

        from ..painanim import blend, curves

        if not self.regions:
            return _fail(self, ValueError("choose at least one body region"))
        try:
            ob, rig, a, b = self._clips(context)
            p = blend.region_weights(a.skeleton, *sorted(self.regions))
            n = min(a.num_frames - self.frame_a, b.num_frames - self.frame_b)
            if n < 1:
                raise ValueError("the start frames leave no overlap between the clips")
            ramp = np.ones(n)
            k = min(self.blend_frames, n)
            ramp[:k] = curves.ratio(self.curve, k)
            out = blend.overlay(a, b, ramp[:, None] * np.asarray(p)[None], self.frame_a, self.frame_b, n)
        except (bake.BakeError, ValueError) as exc:
            return _fail(self, exc)
        act, kept = self._write(context, ob, rig, out, f"{self.action_a} + {self.action_b}")
        self.report({"INFO"}, f"Partial blend ({', '.join(sorted(self.regions))}): {out.num_frames} frames in "
                              f"{act.name}, {kept}")
        return {"FINISHED"}


class PAINANIM_OT_build_hurt_loop(bpy.types.Operator):
    """Make a new action that loops a clip's still stretch (standing, sitting or lying) without visible repeats"""

    bl_idname = "painanim.build_hurt_loop"
    bl_label = "Build Hurt Loop"
    bl_options = {"REGISTER", "UNDO"}

    action: StringProperty(name="Clip", description="Action to loop (default: the Reaction action)")
    seconds: FloatProperty(name="Length", default=8.0, min=0.1, max=3600.0, unit="TIME_ABSOLUTE",
                           description="Length of the loop in seconds")
    seed: IntProperty(name="Seed", default=0, min=0, description="Random seed of the motion-graph walk")
    result_name: StringProperty(name="Result", default="", description="Name of the new action")

    @classmethod
    def poll(cls, context):
        return _poll_armature(cls, context)

    def invoke(self, context, event):
        if not self.action:
            ra = context.active_object.painanim.reaction_action
            self.action = ra.name if ra else ""
        return context.window_manager.invoke_props_dialog(self)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop_search(self, "action", bpy.data, "actions")
        layout.prop(self, "seconds")
        layout.prop(self, "seed")
        layout.prop(self, "result_name")

    def execute(self, context):
        from ..painanim import motiongraph

        ob = _armature(context)
        p = ob.painanim
        name = self.action or (p.reaction_action.name if p.reaction_action else "")
        act = bpy.data.actions.get(name)
        try:
            if act is None:
                raise bake.BakeError(f"no action named {name!r}")
            rig = rig_from_armature(ob)
            f0, m = bake.read_clip(ob, act, rig, context)
            n = max(2, int(round(self.seconds * m.fps)))
            first = last = None
            if p.use_loop_range and p.reaction_action == act:
                first, last = p.loop_start - f0, p.loop_end - f0
            loop, rep = motiongraph.synthesize_loop(m, n, first=first, last=last, seed=self.seed)
        except (bake.BakeError, ValueError) as exc:
            return _fail(self, exc)
        out, slot = keys.write_motion(ob, loop, rig, action_name=self.result_name or f"{name} loop",
                                      frame_start=context.scene.frame_start, rotation_mode="KEEP", assign=False)
        kept = nla.keep_action(ob, out, slot)
        self.report({"INFO"}, f"Hurt loop: {n} frames from frames {rep.first}-{rep.last}, graph {rep.nodes} nodes / "
                              f"{rep.edges} edges, {rep.transitions_used} transitions, in {out.name}, {kept}")
        return {"FINISHED"}


class PAINANIM_OT_set_impact_from_cursor(bpy.types.Operator):
    """Set the impact point from the 3D cursor, in the impact bone's frame at the current frame"""

    bl_idname = "painanim.set_impact_from_cursor"
    bl_label = "Set Impact from Cursor"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _poll_armature(cls, context)

    def execute(self, context):
        import numpy as np

        ob = _armature(context)
        p = ob.painanim
        name = p.impact_bone or _head_bone(ob)
        if name is None or name not in ob.pose.bones:
            return _fail(self, ValueError(f"no impact bone {name!r} on {ob.name}; choose one in the Impact section"))
        depsgraph = context.evaluated_depsgraph_get()
        ev = ob.evaluated_get(depsgraph)
        mw = np.array(ev.matrix_world)
        cursor = np.array(context.scene.cursor.location)
        local = np.linalg.solve(mw, np.append(cursor, 1.0))[:3]
        pb = ev.pose.bones[name]
        m = np.array(pb.matrix)
        rest = np.array(ob.data.bones[name].matrix_local)
        # Core bone frame: armature axes at rest, so G = M B^-1 and p = G^-1 (c - head).
        g = m[:3, :3] @ rest[:3, :3].T
        p.impact_point = g.T @ (local - m[:3, 3])
        p.use_impact_point = True
        p.impact_bone = name
        self.report({"INFO"}, f"Impact point on {name}: ({', '.join(f'{v:.3f}' for v in p.impact_point)}) m")
        return {"FINISHED"}


def _head_bone(ob):
    from ..painanim import roles

    rig = rig_from_armature(ob)
    return roles.detect(rig.skeleton).joint_of("head")


class PAINANIM_OT_load_samples(bpy.types.Operator):
    """Import the sample walk and reaction clips onto one demo armature, ready to bake"""

    bl_idname = "painanim.load_samples"
    bl_label = "Load Samples"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        if context.mode != "OBJECT":
            cls.poll_message_set("Switch to Object mode")
            return False
        return True

    def execute(self, context):
        from . import samples

        try:
            ob = samples.load_samples(context, report=self.report)
        except (ValueError, OSError) as exc:
            return _fail(self, exc)
        self.report({"INFO"}, f"Loaded the sample clips onto {ob.name} at the scene's "
                              f"{scene.scene_fps(context.scene):.4g} fps: press Bake Pain")
        return {"FINISHED"}


classes = (
    PAINANIM_OT_bake_pain,
    PAINANIM_OT_clear_pain,
    PAINANIM_OT_blend_clips,
    PAINANIM_OT_partial_blend,
    PAINANIM_OT_build_hurt_loop,
    PAINANIM_OT_set_impact_from_cursor,
    PAINANIM_OT_load_samples,
)

# Registered in order, unregistered in reverse; errors propagate.
register, unregister = bpy.utils.register_classes_factory(classes)
