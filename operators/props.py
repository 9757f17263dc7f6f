"""``Object.painanim``: the pain settings an armature carries in the .blend file.

One PropertyGroup per armature object mirrors ``painanim.settings.PainSettings`` in
Blender's terms: clips are actions, ranges are scene frames of those actions, times are
seconds, lengths are metres (the armature's space).  Its settings properties are built
from the PainSettings fields' metadata (:func:`property_definitions`): labels, tooltips,
units, limits and choices are declared once, in the core.  ``to_pain_settings`` and
``from_pain_settings`` convert both ways.  The clips, where the bake goes, and the last
bake's stage ranges and quality figures are this group's own properties.
"""

from __future__ import annotations

import dataclasses
import math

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

from ..painanim import report
from ..painanim import settings as _settings
from ..painanim.settings import PainSettings, is_optional

CURVE_ITEMS, HAND_ITEMS, ALIGN_ITEMS = _settings.CURVE_ITEMS, _settings.HAND_ITEMS, _settings.ALIGN_ITEMS
OUTPUT_ITEMS = (
    ("NLA", "NLA Stages", "One NLA track per stage, named 'PainAnim: <stage>'"),
    ("FLATTEN", "Single Action", "Bake the whole timeline into one action on one track"),
)
SCENE_FRAME_LIMIT = 1048574   # Blender's frame limits (ranges are scene frames of an action)
_UNITS = {"seconds": "TIME_ABSOLUTE", "length": "LENGTH"}
_VECTOR_SUBTYPES = {"point": "TRANSLATION", "xyz": "XYZ_LENGTH"}


def _animates_this_armature(self, action):
    """Offer only actions that animate this armature's bones."""
    from .readback import animates_bones

    ob = self.id_data
    return ob is not None and ob.type == "ARMATURE" and animates_bones(action, ob.data.bones.keys())


def reset_clip_frames(props, which: str) -> None:
    """Put the frame ranges of clip ``which`` ("walk", "reaction" or "idle") back to automatic and
    their fields to that clip's whole range (first to last key), so no field keeps the
    frames of another clip's bake; the reaction's event choice goes back to automatic too."""
    action = getattr(props, f"{which}_action")
    first, last = (int(round(x)) for x in action.frame_range) if action is not None else (1, 250)
    for f in dataclasses.fields(PainSettings):
        m = f.metadata
        if m["kind"] == "frames" and m["clip"] == which:
            setattr(props, switch_name(f), False)
            setattr(props, m["props"][0], first)
            setattr(props, m["props"][1], max(last, first + 1))
    if which == "reaction":
        props.use_reaction_event = False


def _clip_changed(props, which: str) -> None:
    """Reset clip ``which``'s frame fields when another action was picked (Blender calls
    this on every assignment, also of the same action: that one keeps its fields)."""
    action = getattr(props, f"{which}_action")
    key = f"_{which}_clip"
    name = action.name_full if action is not None else ""
    if props.get(key) == name:
        return
    props[key] = name
    reset_clip_frames(props, which)


def _walk_changed(self, context):
    _clip_changed(self, "walk")


def _reaction_changed(self, context):
    _clip_changed(self, "reaction")


def _idle_changed(self, context):
    _clip_changed(self, "idle")


def used_values(rep) -> dict:
    """The values the bake of report ``rep`` chose by itself for automatic settings, by
    field name (the Jump and Pose Limits, the loop time, the impact point, the event
    number): only those the bake's settings left automatic.  {} for None."""
    if rep is None:
        return {}
    used = {"loop_threshold": rep.loop.d_threshold, "loop_delta": rep.loop.delta,
            "impact_point": tuple(rep.impact_point)}
    if "hurt_loop" in rep.stage_seconds:
        used["stationary_seconds"] = rep.stage_seconds["hurt_loop"]
    for n, ev in enumerate(rep.events):
        if rep.event is not None and (ev.peak, ev.kind) == (rep.event.peak, rep.event.kind):
            used["reaction_event"] = n
    return {k: v for k, v in used.items() if rep.settings.get(k, 0) is None}


class PAINANIM_PG_stage(bpy.types.PropertyGroup):
    """One stage of the last bake: its name and frame range."""

    name: StringProperty(name="Stage")
    frame_start: IntProperty(name="Start")
    frame_end: IntProperty(name="End")


class PAINANIM_PG_settings(bpy.types.PropertyGroup):
    """PainAnim settings of one armature"""

    # -- clips --------------------------------------------------------------------------
    walk_action: PointerProperty(
        name="Walk", type=bpy.types.Action, poll=_animates_this_armature, update=_walk_changed,
        description="Action with the walk the character is in before and after the hit")
    reaction_action: PointerProperty(
        name="Reaction", type=bpy.types.Action, poll=_animates_this_armature, update=_reaction_changed,
        description="Action with the impact and recovery (e.g. the boxing hit, fall and get-up)")
    idle_action: PointerProperty(
        name="Idle", type=bpy.types.Action, poll=_animates_this_armature, update=_idle_changed,
        description="Optional action with a standing or hurting idle: the hurt loop is made from it instead of "
                    "the reaction's still stretch (empty: the reaction's)")
    frame_start: IntProperty(
        name="Start Frame", default=1, min=-SCENE_FRAME_LIMIT, max=SCENE_FRAME_LIMIT,
        description="Scene frame where the baked timeline starts")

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

    def last_bake(self):
        """The last bake's :class:`~painanim.report.PainReport` (parsed once per bake,
        not on every redraw), or None."""
        return report.cached(self.last_report)


def switch_name(f: dataclasses.Field) -> str:
    """The BoolProperty that turns an optional field's automatic behaviour off."""
    return f.metadata.get("switch", (f"use_{f.name}",))[0]


def seconds_name(prop: str) -> str:
    """The seconds view of frame property ``prop`` (``reaction_start_seconds``)."""
    return f"{prop}_seconds"


def _scene_rate() -> float:
    from .scene import scene_fps

    sc = bpy.context.scene
    return scene_fps(sc) if sc is not None else 30.0


def _seconds_property(prop: str, clip: str, name: str, what: str):
    """A FloatProperty showing frame property ``prop`` as seconds from the first key of the
    ``clip`` action at the scene's rate (what the Seconds unit draws); setting it sets
    ``prop`` to the nearest frame, so both always agree."""
    def get(self):
        return float(getattr(self, prop) - _frame0(self, clip)) / _scene_rate()

    def set_(self, value):
        frame = round(value * _scene_rate()) + _frame0(self, clip) if math.isfinite(value) else 0
        setattr(self, prop, int(min(max(frame, -SCENE_FRAME_LIMIT), SCENE_FRAME_LIMIT)))

    return FloatProperty(name=name, unit="TIME_ABSOLUTE", get=get, set=set_, precision=2, step=10,
                         min=-SCENE_FRAME_LIMIT, max=SCENE_FRAME_LIMIT,
                         description=f"{what}: seconds from the {clip} action's first key (the nearest frame)")


def _limits(m: dict) -> dict:
    return {k: m[k] for k in ("min", "max", "soft_min", "soft_max") if k in m}


def _field_properties(f: dataclasses.Field) -> dict:
    """``{identifier: bpy property}`` for one PainSettings field (its value, and the
    switch of an optional one); {} for a field the host decides.  Reads only metadata."""
    m = f.metadata
    if "decided_by" in m:
        return {}
    kind, label, desc = m["kind"], m["label"], m["description"]
    out = {}
    if is_optional(f):
        name, text = m.get("switch", (switch_name(f), f"Custom {label}"))
        out[name] = BoolProperty(name=text, default=False, description=f"Use the {label.lower()} below "
                                                                        f"(off: {m['auto']})")
    value = m["custom"] if is_optional(f) else f.default
    common = {"name": label, "description": desc}
    if kind == "frames":
        for prop, word, name, frame in zip(m["props"], ("First", "Last"), ("Start", "End"), value):
            out[prop] = IntProperty(name=name, default=frame, min=-SCENE_FRAME_LIMIT, max=SCENE_FRAME_LIMIT,
                                    description=f"{word} of the {label.lower()}: a frame of the {m['clip']} action")
            out[seconds_name(prop)] = _seconds_property(prop, m["clip"], name, f"{word} of the {label.lower()}")
    elif kind == "number":
        unit = {"unit": _UNITS[m["unit"]]} if m.get("unit") in _UNITS else {}
        out[f.name] = FloatProperty(default=value, **unit, **_limits(m), **common)
    elif kind == "integer":
        out[f.name] = IntProperty(default=value, **_limits(m), **common)
    elif kind == "choice":
        out[f.name] = EnumProperty(items=m["items"], default=value, **common)
    elif kind == "vector":
        out[f.name] = FloatVectorProperty(size=len(value), default=value, unit="LENGTH",
                                          subtype=_VECTOR_SUBTYPES[m["vector"]], **_limits(m), **common)
    elif kind == "text":
        blank = m.get("blank")
        out[f.name] = StringProperty(name=label, default="" if blank else value,
                                     description=f"{desc} (empty: {blank})" if blank else desc)
    return out


def property_definitions(settings_cls=PainSettings) -> dict:
    """``{identifier: bpy property}`` for every field of ``settings_cls`` (PainSettings or a
    dataclass derived from it), in field order.  Does not register anything."""
    out = {}
    for f in dataclasses.fields(settings_cls):
        out.update(_field_properties(f))
    return out


def make_settings_group(name: str, settings_cls=PainSettings) -> type:
    """A new (unregistered) PropertyGroup class called ``name`` with the properties of
    every field of ``settings_cls``, nothing else."""
    return type(name, (bpy.types.PropertyGroup,), {"__annotations__": property_definitions(settings_cls),
                                                   "__doc__": f"Settings of {settings_cls.__name__}"})


def _frame0(props, which: str) -> int:
    action = getattr(props, f"{which}_action", None)
    return int(round(action.frame_range[0])) if action else 0


def _core_value(props, f: dataclasses.Field, frame0: dict):
    """The core's value of field ``f`` from the Blender properties ``props``."""
    m = f.metadata
    if is_optional(f) and not getattr(props, switch_name(f)):
        return None
    if m["kind"] == "frames":
        first, last = (getattr(props, name) for name in m["props"])
        f0 = frame0[m["clip"]]
        if getattr(props, "range_unit", "frames") == "seconds":   # the same frames, in seconds
            return (first - f0) / frame0["fps"], (last - f0) / frame0["fps"]
        return first - f0, last - f0
    value = getattr(props, f.name)
    if m["kind"] in ("number", "vector"):
        # Blender keeps single precision: a limit such as 0.01 reads back as 0.0099999998.
        clamp = [min(max(float(x), m["min"]), m["max"]) for x in (value if m["kind"] == "vector" else (value,))]
        return tuple(clamp) if m["kind"] == "vector" else clamp[0]
    if m["kind"] == "text" and "blank" in m and not value:
        return f.default
    return value


def to_pain_settings(props, fps: float, *, reaction_frame0: int = None, walk_frame0: int = None,
                     idle_frame0: int = None, settings_cls=PainSettings):
    """A validated ``settings_cls`` (PainSettings by default) from the armature's properties.

    ``reaction_frame0`` / ``walk_frame0`` / ``idle_frame0`` are the scene frames of the clips' frame 0
    (default: the first key of each action), so action frames become clip frames.
    ``fps`` is the scene's frame rate; the other fields the host decides keep their
    defaults.  Raises ValueError naming a bad setting.  Does not change ``props``.
    """
    frame0 = {"reaction": _frame0(props, "reaction") if reaction_frame0 is None else reaction_frame0,
              "walk": _frame0(props, "walk") if walk_frame0 is None else walk_frame0,
              "idle": _frame0(props, "idle") if idle_frame0 is None else idle_frame0, "fps": fps}
    host = {"fps": fps}
    values = {}
    for f in dataclasses.fields(settings_cls):
        if "decided_by" in f.metadata:
            if f.name in host:
                values[f.name] = host[f.name]
        else:
            values[f.name] = _core_value(props, f, frame0)
    return settings_cls(**values).validate()


def from_pain_settings(props, settings, *, reaction_frame0: int = 0, walk_frame0: int = 0, idle_frame0: int = 0,
                       fps: float = None) -> None:
    """Set the armature's properties ``props`` from ``settings`` (the inverse of
    :func:`to_pain_settings`; a None field turns its switch off and keeps the value
    shown; ranges in seconds become the nearest frames at ``fps``, default the scene's).
    Fields the host decides are left out.  Does not mutate ``settings``."""
    frame0 = {"reaction": reaction_frame0, "walk": walk_frame0, "idle": idle_frame0}
    rate = _scene_rate() if fps is None else fps
    per_frame = rate if settings.range_unit == "seconds" else 1
    for f in dataclasses.fields(settings):
        m = f.metadata
        if "decided_by" in m:
            continue
        value = getattr(settings, f.name)
        if is_optional(f):
            setattr(props, switch_name(f), value is not None)
            if value is None:
                continue
        if m["kind"] == "frames":
            for name, frame in zip(m["props"], value):
                setattr(props, name, int(round(frame * per_frame)) + frame0[m["clip"]])
        elif m["kind"] == "text" and "blank" in m and value == f.default:
            setattr(props, f.name, "")
        else:
            setattr(props, f.name, value)


PAINANIM_PG_settings.__annotations__.update(property_definitions(PainSettings))
classes = (PAINANIM_PG_stage, PAINANIM_PG_settings)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Object.painanim = PointerProperty(type=PAINANIM_PG_settings)


def unregister():
    del bpy.types.Object.painanim
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
