"""The "Pain" tab of the 3D View sidebar: every setting of the active armature, the
operators, the last bake's stages and quality figures, and the per-stage tracks.

UI only: it draws ``Object.painanim`` and calls operators; the work happens in
``operators/``.  Each sub-panel draws one section of the PainSettings fields from their
metadata (:func:`draw_section`), so a new field shows up in its section by itself; the
clips, buttons and results around them are drawn here.
"""

from textwrap import wrap

import bpy

from ..operators import rigmap
from ..operators.nla import TRACK_PREFIX
from ..operators.props import seconds_name, switch_name, used_values
from ..painanim.roles import ROLES
from ..painanim.settings import PainSettings, is_optional, section_fields


def _settings(context):
    ob = context.active_object
    if ob is None or ob.type != "ARMATURE":
        return None, None
    return ob, ob.painanim


class _PainPanel:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Pain"


class PAINANIM_PT_main(_PainPanel, bpy.types.Panel):
    """PainAnim: import mocap and make it hurt"""

    bl_label = "PainAnim"
    bl_idname = "PAINANIM_PT_main"

    def draw(self, context):
        layout = self.layout
        col = layout.column(align=True)
        col.operator("painanim.load_samples", text="Load Samples", icon="FILE_MOVIE")
        col.operator("painanim.import_bvh", text="Import BVH", icon="IMPORT")
        ob, p = _settings(context)
        if p is None:
            layout.label(text="Select an armature to make it hurt", icon="INFO")
            return
        row = layout.row(align=True)
        row.scale_y = 1.4
        row.operator("painanim.bake_pain", text="Bake Pain", icon="RENDER_ANIMATION")
        row.operator("painanim.clear_pain", text="", icon="TRASH")


class _SubPanel(_PainPanel):
    bl_parent_id = "PAINANIM_PT_main"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return _settings(context)[1] is not None

    def draw(self, context):
        ob, p = _settings(context)
        layout = self.layout
        layout.use_property_split = True
        self.draw_settings(layout, ob, p)


LABEL_FIT = 12
"""Most characters of a label that fit the left column of the sidebar at its default width
(longer ones are cut: "Reaction Fra...")."""


def auto_text(f, used: dict, unit: str = "m") -> str:
    """What a field left automatic shows: "Auto", with the value the last bake used when
    ``used`` (:func:`..operators.props.used_values`) has it, e.g. "Auto (12.56 m)"."""
    value = used.get(f.name)
    if value is None:
        return "Auto"
    m = f.metadata
    length = " m" if unit == "m" else ""
    if m["kind"] == "vector":
        shown = ", ".join(f"{x * 100:.0f}" for x in value) + " cm" if unit == "m" else ", ".join(
            f"{x:.3g}" for x in value)
    elif m.get("unit") == "length":
        shown = f"{value:.2f}{length}"
    elif m.get("unit") == "seconds":
        shown = f"{value:.1f} s"
    else:
        shown = f"{value:g}"
    return f"Auto ({shown})"


def _optional(layout, p, f, used, heading=None):
    """A field that is automatic unless its check box is on: the check box, then the
    value while it is on, else what the bake uses ("Auto (12.56 m)")."""
    m, flag = f.metadata, switch_name(f)
    row = layout.row(heading=heading or m["label"], align=True)
    row.prop(p, flag, text="")
    sub = row.row(align=True)
    if m["kind"] == "frames":   # the fields show the frames the last bake chose (or those in seconds)
        sub.active = getattr(p, flag)
        seconds = getattr(p, "range_unit", "frames") == "seconds"
        for name in m["props"]:
            sub.prop(p, seconds_name(name) if seconds else name, text="")
    elif getattr(p, flag):
        sub.prop(p, f.name, text="")
    else:
        sub.active = False
        sub.label(text=auto_text(f, used, used.get("_unit", "m")))


def _draw_field(layout, ob, p, f, used=None, heading=None) -> None:
    """One PainSettings field, drawn as its metadata says (see ``painanim.settings``);
    ``used`` the values the last bake chose for automatic fields, ``heading`` a label
    instead of the field's own."""
    m = f.metadata
    used = used if used is not None else {}
    if "decided_by" in m:
        layout.label(text=f"{m['label']}: {m['decided_by']}")
    elif m["kind"] == "vector" and is_optional(f):
        layout.prop(p, switch_name(f))
        if getattr(p, switch_name(f)):
            layout.prop(p, f.name)
        else:
            row = layout.row()
            row.active = False
            row.label(text=auto_text(f, used, used.get("_unit", "m")))
    elif is_optional(f):
        _optional(layout, p, f, used, heading)
    elif m.get("search") == "bones":
        layout.prop_search(p, f.name, ob.data, "bones", **({"text": heading} if heading else {}))
    else:
        layout.prop(p, f.name, **({"text": heading} if heading else {}))


def _used(p) -> dict:
    """What the last bake chose for automatic fields (with the motion's unit as "_unit")."""
    rep = p.last_bake()
    return dict(used_values(rep), _unit=rep.unit) if rep is not None else {}


def draw_section(layout, ob, p, section: str, settings_cls=PainSettings, after=None) -> None:
    """Draw every field of ``settings_cls`` in ``section`` onto ``layout``; ``after`` maps a
    field name to a callable ``(layout)`` drawn right after that field (e.g. a button)."""
    used = _used(p) if hasattr(p, "last_bake") else {}
    for f in section_fields(section, settings_cls):
        _draw_field(layout, ob, p, f, used)
        if after and f.name in after:
            after[f.name](layout)


def _draw_clip(layout, ob, p, which: str, fields: list, used: dict) -> None:
    """A clip: its name on a row of its own (the field gets the sidebar's whole width, so
    "Walk (CMU 131)" is not cut), then its fields with short headings."""
    col = layout.column(align=True)
    col.use_property_split = False
    col.label(text=f"{which.capitalize()} Clip")
    col.prop(p, f"{which}_action", text="")
    for f in fields:
        short = "Frames" if f.metadata["kind"] == "frames" else None
        _draw_field(layout, ob, p, f, used, heading=short)


class PAINANIM_PT_clips(_SubPanel, bpy.types.Panel):
    bl_label = "Clips"
    bl_idname = "PAINANIM_PT_clips"
    bl_options = set()
    section = "clips"

    def draw_settings(self, layout, ob, p):
        used = _used(p)
        fields = section_fields("clips")
        for which in ("walk", "reaction", "idle"):
            _draw_clip(layout, ob, p, which, [f for f in fields if f.name.startswith(which)], used)
        shown = {f.name for f in fields if f.name.startswith(("walk", "reaction", "idle"))}
        for f in fields:
            if f.name == "range_unit":   # Frames | Seconds, for every range above
                layout.prop(p, f.name, expand=True)
            elif f.name not in shown:
                _draw_field(layout, ob, p, f, used)
        layout.prop(p, "frame_start")


class PAINANIM_PT_impact(_SubPanel, bpy.types.Panel):
    bl_label = "Impact"
    bl_idname = "PAINANIM_PT_impact"
    section = "impact"

    def draw_settings(self, layout, ob, p):
        draw_section(layout, ob, p, "impact", after={"impact_point": lambda lay: lay.operator(
            "painanim.set_impact_from_cursor", icon="PIVOT_CURSOR")})


class PAINANIM_PT_timing(_SubPanel, bpy.types.Panel):
    bl_label = "Pain and Timing"
    bl_idname = "PAINANIM_PT_timing"
    section = "timing"

    def draw_settings(self, layout, ob, p):
        row = layout.row(align=True)
        row.menu("PAINANIM_MT_pain_presets", text=bpy.types.PAINANIM_MT_pain_presets.bl_label)
        row.operator("painanim.pain_preset_add", text="", icon="ADD")
        row.operator("painanim.pain_preset_add", text="", icon="REMOVE").remove_active = True
        draw_section(layout, ob, p, "timing")


class PAINANIM_PT_blending(_SubPanel, bpy.types.Panel):
    bl_label = "Blending"
    bl_idname = "PAINANIM_PT_blending"
    section = "blending"

    def draw_settings(self, layout, ob, p):
        draw_section(layout, ob, p, "blending")
        col = layout.column(align=True)
        col.operator("painanim.blend_clips", icon="IPO_EASE_IN_OUT")
        col.operator("painanim.partial_blend", icon="GROUP_BONE")


class PAINANIM_PT_hand(_SubPanel, bpy.types.Panel):
    bl_label = "Hand"
    bl_idname = "PAINANIM_PT_hand"
    section = "hand"

    def draw_settings(self, layout, ob, p):
        draw_section(layout, ob, p, "hand")


class PAINANIM_PT_loop(_SubPanel, bpy.types.Panel):
    bl_label = "Hurt Loop"
    bl_idname = "PAINANIM_PT_loop"
    section = "loop"

    def draw_settings(self, layout, ob, p):
        draw_section(layout, ob, p, "loop")
        layout.operator("painanim.build_hurt_loop", icon="FILE_REFRESH")


class PAINANIM_PT_bake(_SubPanel, bpy.types.Panel):
    """Where the bake goes and what the last one gave (the Bake button is at the top)."""

    bl_label = "Output"
    bl_idname = "PAINANIM_PT_bake"
    bl_options = set()
    section = "output"

    def draw_settings(self, layout, ob, p):
        layout.prop(p, "output_mode")
        layout.prop(p, "fit_scene_range")
        draw_section(layout, ob, p, "output")
        if len(p.stages):
            box = layout.box()
            box.label(text="Stages (click to go there)", icon="SEQUENCE")
            frame = bpy.context.scene.frame_current
            for st in p.stages:
                row = box.row()
                op = row.operator("painanim.jump_to_stage", text=st.name.replace("_", " ").capitalize(),
                                  icon="MARKER_HLT" if st.frame_start <= frame <= st.frame_end else "MARKER",
                                  emboss=False)
                op.frame, op.stage = st.frame_start, st.name
                row.label(text=f"{st.frame_start} - {st.frame_end}")
        rep = p.last_bake()
        if rep is not None:
            draw_last_bake(layout, rep)


EVENT_LINE = 34
"""Characters of a line of text at the default sidebar width, inside a box."""


def _length(rep, value: float) -> str:
    return f"{value * 100:.1f} cm" if rep.unit == "m" else f"{value:.3g} (clip units)"


def draw_last_bake(layout, rep) -> None:
    """The last bake: what to look at first (its notices), what it reacted to and where
    the hand went, then the figures in a collapsed part."""
    box = layout.box()
    notices = rep.notices()
    box.label(text="Last Bake" + (f": {len(notices)} to look at" if notices else ": clean"),
              icon="ERROR" if notices else "CHECKMARK")
    for text in notices:
        box.label(text=text, icon="DOT")
    if rep.event is not None:
        side = f", from the {rep.event.from_side}" if rep.event.from_side else ""
        box.label(text=f"Reacts to: {rep.event.kind.replace('_', ' ')} at {rep.event.peak / rep.fps:.1f} s{side}")
    box.label(text=f"Hand: {rep.hand}, on the {rep.impact_side} of the {rep.impact_bone}")
    if rep.events:
        header, body = box.panel("PAINANIM_bake_events", default_closed=True)
        header.label(text=f"Reaction Events ({len(rep.events)})")
        if body is not None:
            for line in wrap(f"Why: {rep.event_reason}" if rep.event_reason else "", EVENT_LINE):
                body.label(text=line)
            for n, ev in enumerate(rep.events):
                side = f", from the {ev.from_side}" if ev.from_side else ""
                chosen = rep.event is not None and ev.peak == rep.event.peak and ev.kind == rep.event.kind
                body.label(text=f"{n}: {ev.kind.replace('_', ' ')} at {ev.peak / rep.fps:.1f} s{side}",
                           icon="RIGHTARROW" if chosen else "BLANK1")
    header, body = box.panel("PAINANIM_bake_figures", default_closed=True)
    header.label(text="Figures")
    if body is None:
        return
    body.label(text=f"Palm to target: {_length(rep, rep.palm_error_max or 0.0)} (held frames)")
    body.label(text=f"Worst jump: {rep.worst_pop_ratio:.2f}x the clips around it")
    body.label(text=f"Hurt loop: {rep.loop.frames / rep.fps:.1f} s, {rep.loop.transitions_used} transitions, "
                    f"from")
    for line in wrap(rep.loop_source or rep.loop_material, EVENT_LINE):
        body.label(text=line, icon="BLANK1")
    body.label(text=f"Back to the walk: {_length(rep, rep.final_walk_error)}")
    for text, bad in rep.quality.lines() if rep.quality is not None else ():   # docs/design.md §8, flagged
        body.label(text=text, icon="ERROR" if bad else "BLANK1")


class PAINANIM_PT_bones(_SubPanel, bpy.types.Panel):
    """Which bone plays each body part: greyed where none does; editable, and saved as a
    rig map that later imports and bakes use."""

    bl_label = "Bone Map"
    bl_idname = "PAINANIM_PT_bones"

    def draw(self, context):
        ob, p = _settings(context)
        layout = self.layout
        try:
            skel, rm = rigmap.detected(ob)
        except (ValueError, KeyError, IndexError) as exc:
            layout.label(text=str(exc), icon="ERROR")
            return
        rows = {r.role: r for r in ob.data.painanim_bones.roles}
        shown = rigmap.table(ob)
        layout.label(text=f"Edited ({len(rows)} roles)" if rows else f"Found with the {rm.rig} map",
                     icon="GREASEPENCIL" if rows else "VIEWZOOM")
        col = layout.column(align=True)
        for role in ROLES:
            split = col.split(factor=0.4, align=True)
            split.active = bool(shown.get(role))
            split.label(text=rigmap.role_title(role))
            if role in rows:
                split.prop_search(rows[role], "bone", ob.data, "bones", text="")
            else:
                split.label(text=shown.get(role) or "none", icon="BONE_DATA" if shown.get(role) else "BLANK1")
        for line in rigmap.unused_lines(*rigmap.unused_bones(skel, shown), limit=0):
            layout.label(text=line)
        row = layout.row(align=True)
        row.operator("painanim.edit_bone_map", text="Find Again" if rows else "Edit", icon="GREASEPENCIL")
        row.operator("painanim.save_rig_map", icon="FILE_TICK")


class PAINANIM_PT_tracks(_SubPanel, bpy.types.Panel):
    bl_label = "Stage Tracks"
    bl_idname = "PAINANIM_PT_tracks"
    bl_parent_id = "PAINANIM_PT_bake"

    @classmethod
    def poll(cls, context):
        ob, p = _settings(context)
        return ob is not None and ob.animation_data is not None

    def draw(self, context):
        ob, p = _settings(context)
        layout = self.layout
        tracks = [t for t in reversed(ob.animation_data.nla_tracks) if t.name.startswith(TRACK_PREFIX)]
        if not tracks:
            layout.label(text="No PainAnim tracks yet")
            return
        for t in tracks:
            row = layout.row(align=True)
            row.label(text=t.name[len(TRACK_PREFIX):].replace("_", " "))
            row.prop(t, "mute", text="", emboss=False, icon="HIDE_ON" if t.mute else "HIDE_OFF")
            row.prop(t, "is_solo", text="", emboss=False, icon="SOLO_ON" if t.is_solo else "SOLO_OFF")


classes = (
    PAINANIM_PT_main,
    PAINANIM_PT_clips,
    PAINANIM_PT_impact,
    PAINANIM_PT_timing,
    PAINANIM_PT_blending,
    PAINANIM_PT_hand,
    PAINANIM_PT_loop,
    PAINANIM_PT_bake,
    PAINANIM_PT_tracks,
    PAINANIM_PT_bones,
)

# Registered in order, unregistered in reverse; errors propagate.
register, unregister = bpy.utils.register_classes_factory(classes)
