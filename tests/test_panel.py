"""The sidebar and the armature's properties come from the PainSettings fields' metadata:
every field is drawn in its section with the core's default, limits and words, and a
field added to a PainSettings subclass shows up with no other edit."""

import dataclasses
import math
import re
from types import MethodType, SimpleNamespace

import pytest
from recording_layout import RecordingLayout

# Paper symbols and references an artist should not have to read in a tooltip.
PAPER_WORDS = re.compile(r"\b(P0|tau|theta|lambda|delta|t_hand|t_b|d_threshold)\b|§|\bpaper\b", re.IGNORECASE)


def _armature(bpy):
    arm = bpy.data.armatures.new("Rig")
    ob = bpy.data.objects.new("Rig", arm)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    return ob


def _switch_all(p, on: bool):
    """Every "automatic unless ticked" switch of ``p`` on or off."""
    for name, prop in p.bl_rna.properties.items():
        if name.startswith("use_") and prop.type == "BOOLEAN":
            setattr(p, name, on)


def _draw(bpy, cls):
    """What panel class ``cls`` draws for the active object."""
    layout = RecordingLayout(bpy)
    panel = SimpleNamespace(layout=layout)
    if hasattr(cls, "draw_settings"):
        panel.draw_settings = MethodType(cls.draw_settings, panel)
    cls.draw(panel, bpy.context)
    return layout


def _names(f):
    """The Blender properties of PainSettings field ``f``."""
    m = f.metadata
    out = list(m["props"]) if m["kind"] == "frames" else [f.name]
    if "auto" in m:
        out.append(m["switch"][0])
    return out


def _close(a, b):
    return math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-9)   # Blender stores floats in single precision


def _check_property(rna, f):
    """The Blender property of field ``f`` carries the core's default, limits and words."""
    m = f.metadata
    prop = rna.properties[f.name]
    assert prop.name == m["label"] and prop.description == m["description"] or m["kind"] == "text"
    want = m["custom"] if "auto" in m else f.default
    if m["kind"] in ("number", "integer"):
        assert _close(prop.default, want), f"{f.name}: default {prop.default} != {want}"
        assert _close(prop.hard_min, m["min"]) and _close(prop.hard_max, m["max"]), f.name
        assert _close(prop.soft_min, m.get("soft_min", m["min"])), f.name
        assert _close(prop.soft_max, m.get("soft_max", m["max"])), f.name
        assert prop.unit == {"seconds": "TIME_ABSOLUTE", "length": "LENGTH"}.get(m.get("unit"), "NONE"), f.name
    elif m["kind"] == "vector":
        assert all(_close(a, b) for a, b in zip(prop.default_array, want)) and prop.array_length == len(want)
        assert _close(prop.hard_min, m["min"]) and _close(prop.hard_max, m["max"]), f.name
        assert prop.unit == "LENGTH"
    elif m["kind"] == "choice":
        assert prop.default == want
        assert [(i.identifier, i.name, i.description) for i in prop.enum_items] == list(m["items"])
    elif m["kind"] == "text":
        assert prop.default == ("" if "blank" in m else want)
        assert m["description"] in prop.description


def test_every_setting_is_drawn_in_its_section_with_the_cores_default_and_limits(bl):
    bpy = bl.bpy
    core = bl.sub("painanim.settings")
    sidebar = bl.sub("panels.sidebar")
    rna = bl.sub("operators.props").PAINANIM_PG_settings.bl_rna
    p = _armature(bpy).painanim
    panels = {cls.section: cls for cls in sidebar.classes if hasattr(cls, "section")}
    assert set(panels) == {key for key, _ in core.SECTIONS}, "a settings section with no panel"
    automatic = {key: _draw(bpy, cls) for key, cls in panels.items()}
    _switch_all(p, True)   # a ticked switch shows its field
    drawn = {key: _draw(bpy, cls) for key, cls in panels.items()}
    for f in dataclasses.fields(core.PainSettings):
        m = f.metadata
        layout = drawn[m["section"]]
        text = m["label"] + " " + m["description"] + " " + m.get("auto", "")
        assert not PAPER_WORDS.search(text), f"{f.name}: paper words in {text!r}"
        if "decided_by" in m:
            assert f"{m['label']}: {m['decided_by']}" in layout.labels(), f.name
            assert f.name not in rna.properties
            continue
        missing = set(_names(f)) - set(layout.props())
        assert not missing, f"{f.name}: {sorted(missing)} not drawn in the {m['section']!r} panel"
        if "auto" in m:
            switch = rna.properties[m["switch"][0]]
            assert switch.type == "BOOLEAN" and switch.default is False and m["auto"] in switch.description
            if m["kind"] != "frames":   # unticked: "Auto" instead of a value that is not the one used
                assert f.name not in automatic[m["section"]].props(), f.name
                assert switch.identifier in automatic[m["section"]].props(), f.name
                assert "Auto" in automatic[m["section"]].labels()
        if m["kind"] == "frames":
            for name, frame in zip(m["props"], m["custom"]):
                assert rna.properties[name].default == frame
        else:
            _check_property(rna, f)


def test_settings_round_trip_through_the_properties(bl):
    bpy = bl.bpy
    core = bl.sub("painanim.settings")
    props = bl.sub("operators.props")
    p = _armature(bpy).painanim
    default = props.to_pain_settings(p, 30.0)
    want = core.PainSettings(fps=30.0)
    for f in dataclasses.fields(want):
        a, b = getattr(default, f.name), getattr(want, f.name)
        assert a == b or _close(a, b), f"{f.name}: {a!r} from the panel's defaults, {b!r} in the core"
    custom = core.PainSettings(
        impact_bone="Head", impact_point=(0.0, -0.1, 0.05), head_radius=0.09, hand="left",
        reaction_range=(10, 200), loop_range=(60, 150), walk_range=(0, 90), pain_strength=2.0,
        stationary_seconds=3.0, loop_delta=2.0, loop_threshold=0.25, arc=(0.1, 0.2, 0.05), seed=7,
        loop_blend_frames=9, blend_curve="sine", align="xyz", fps=30.0)
    props.from_pain_settings(p, custom, reaction_frame0=5, walk_frame0=-3)
    assert (p.reaction_start, p.loop_end, p.walk_start) == (15, 155, -3)
    back = props.to_pain_settings(p, 30.0, reaction_frame0=5, walk_frame0=-3)
    for f in dataclasses.fields(custom):
        a, b = getattr(back, f.name), getattr(custom, f.name)
        if isinstance(b, tuple):
            assert len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b)), f.name
        else:
            assert a == b or _close(a, b), f"{f.name}: {a!r} != {b!r}"
    props.from_pain_settings(p, core.PainSettings())
    assert p.impact_bone == "" and not p.use_impact_point and not p.use_loop_range


def test_every_property_at_its_limits_gives_settings_the_core_accepts(bl):
    """Blender keeps floats in single precision (0.01 reads back as 0.0099999998): a
    property at its limit must still be a value the core accepts."""
    bpy = bl.bpy
    core = bl.sub("painanim.settings")
    props = bl.sub("operators.props")
    p = _armature(bpy).painanim
    rna = p.bl_rna
    checked = 0
    for f in dataclasses.fields(core.PainSettings):
        m = f.metadata
        if m["kind"] not in ("number", "vector", "integer") or "decided_by" in m:
            continue
        for limit in ("hard_min", "hard_max"):
            if (f.name, limit) in (("theta_lower", "hard_min"), ("theta_upper", "hard_max")) or (
                    limit == "hard_max" and m.get("unit") == "seconds" and m["max"] > 60):
                continue   # below theta_upper / beyond the result's budget with the other defaults
            value = getattr(rna.properties[f.name], limit)
            if "auto" in m:
                setattr(p, m["switch"][0], True)
            setattr(p, f.name, (value,) * 3 if m["kind"] == "vector" else value)
            s = props.to_pain_settings(p, 30.0)
            got = getattr(s, f.name)
            assert all(_close(x, value) for x in (got if m["kind"] == "vector" else (got,))), f.name
            checked += 1
            props.from_pain_settings(p, core.PainSettings())
            setattr(p, f.name, m.get("custom", f.default))
    assert checked > 30


def test_a_new_field_shows_up_in_the_panel_with_no_other_edit(bl):
    bpy = bl.bpy
    core = bl.sub("painanim.settings")
    props = bl.sub("operators.props")
    sidebar = bl.sub("panels.sidebar")

    @dataclasses.dataclass
    class More(core.PainSettings):
        wobble_seconds: float = core.setting(
            0.7, "number", label="Wobble", description="How long the knees wobble, in seconds", section="timing",
            unit="seconds", min=0.0, max=5.0, soft_max=2.0)
        wobble_side: str = core.setting(
            "left", "choice", label="Wobble Side", description="Which knee wobbles", section="hand",
            items=(("left", "Left", "The left knee"), ("right", "Right", "The right knee")))
        sway: float | None = core.setting(
            None, "number", label="Sway", description="How far the body sways, a length", section="loop",
            unit="length", min=0.0, max=3.0, custom=0.25, switch=("use_sway", "Custom Sway"), auto="none")

    group = props.make_settings_group("PAINANIM_PG_probe", More)
    bpy.utils.register_class(group)
    bpy.types.Scene.painanim_probe = bpy.props.PointerProperty(type=group)
    try:
        ob = _armature(bpy)
        p = bpy.context.scene.painanim_probe
        rna = p.bl_rna
        for f in dataclasses.fields(More):
            if "decided_by" not in f.metadata:
                assert set(_names(f)) <= set(rna.properties.keys()), f.name
        _check_property(rna, next(f for f in dataclasses.fields(More) if f.name == "wobble_seconds"))
        p.use_sway = True   # ticked: its field is drawn (unticked it says "Auto")
        for section, names in (("timing", {"wobble_seconds"}), ("hand", {"wobble_side"}),
                               ("loop", {"sway", "use_sway"})):
            layout = RecordingLayout(bpy)
            sidebar.draw_section(layout, ob, p, section, More)
            assert names <= set(layout.props()), section
        p.use_sway = False
        s = props.to_pain_settings(p, 30.0, settings_cls=More)
        assert type(s) is More and _close(s.wobble_seconds, 0.7) and s.wobble_side == "left" and s.sway is None
        p.wobble_seconds, p.wobble_side, p.use_sway, p.sway = 1.25, "right", True, 0.5
        s = props.to_pain_settings(p, 30.0, settings_cls=More)
        assert (s.wobble_seconds, s.wobble_side, s.sway) == (1.25, "right", 0.5)
        with pytest.raises(TypeError):   # Blender holds the field's limits too
            p.wobble_side = 3
        p.wobble_seconds = 99.0
        assert p.wobble_seconds == 5.0
    finally:
        del bpy.types.Scene.painanim_probe
        bpy.utils.unregister_class(group)


def _draw_all(bpy, sidebar):
    """Every panel that polls for the active object, drawn into one recording layout."""
    layout = RecordingLayout(bpy)
    for cls in sidebar.classes:
        if hasattr(cls, "poll") and not cls.poll(bpy.context):
            continue
        panel = SimpleNamespace(layout=RecordingLayout(bpy, layout.log, layout.shown))
        if hasattr(cls, "draw_settings"):
            panel.draw_settings = MethodType(cls.draw_settings, panel)
        cls.draw(panel, bpy.context)
    return layout


CHECK_FIT = 20   # characters of a check box's text that fit the right-hand column


def test_labels_fit_the_default_sidebar_and_there_is_one_bake_button(bl):
    """In a split layout the label column holds about 12 characters at the default
    sidebar width ("Reaction Fra..." was cut); every label and heading drawn there fits,
    with the automatic fields on and off, before and after a bake."""
    bpy = bl.bpy
    sidebar = bl.sub("panels.sidebar")
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    p = bpy.context.view_layer.objects.active.painanim
    layouts = [_draw_all(bpy, sidebar)]
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    layouts.append(_draw_all(bpy, sidebar))
    _switch_all(p, True)
    layouts.append(_draw_all(bpy, sidebar))
    checked = 0
    for layout in layouts:
        bakes = [name for kind, _, name in layout.log if name == "painanim.bake_pain"]
        assert len(bakes) == 1, f"{len(bakes)} Bake buttons"
        for kind, text, split in layout.shown:
            if not split or not text:
                continue
            limit = CHECK_FIT if kind == "check" else sidebar.LABEL_FIT
            assert len(text) <= limit, f"{kind} {text!r} is cut at the default sidebar width"
            checked += 1
    assert checked > 60
    # The clips get the whole width: their names are not cut either.
    for layout in layouts:
        clips = [(text, split) for kind, text, split in layout.shown if kind == "prop" and text in ("Walk", "Reaction")]
        assert clips == [("Walk", False), ("Reaction", False)] or not clips


def test_automatic_fields_show_the_value_the_bake_used(bl):
    bpy = bl.bpy
    sidebar = bl.sub("panels.sidebar")
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    p = bpy.context.view_layer.objects.active.painanim
    before = _draw_all(bpy, sidebar).labels()
    assert "Auto" in before and not any(t.startswith("Auto (") for t in before)
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    rep = p.last_bake()
    labels = _draw_all(bpy, sidebar).labels()
    assert f"Auto ({rep.loop.d_threshold:.2f} m)" in labels
    assert f"Auto ({rep.loop.delta:.2f} m)" in labels
    assert f"Auto ({rep.stage_seconds['hurt_loop']:.1f} s)" in labels
    if rep.event is not None:
        n = next(i for i, ev in enumerate(rep.events) if ev.peak == rep.event.peak)
        assert f"Auto ({n})" in labels
    # A value the user typed is not "what the bake chose": ticked and baked, then unticked,
    # the field says only "Auto" again.
    p.use_loop_threshold, p.loop_threshold = True, 3.0
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    p.use_loop_threshold = False
    labels = _draw_all(bpy, sidebar).labels()
    assert "Auto (3.00 m)" not in labels and f"Auto ({p.last_bake().loop.delta:.2f} m)" in labels


def test_frame_fields_reset_when_their_clip_changes(bl):
    bpy = bl.bpy
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    p = ob.painanim
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    walk = p.walk_action
    chosen = (p.walk_start, p.walk_end, p.reaction_start, p.reaction_end, p.loop_start, p.loop_end)
    p.use_walk_range = p.use_loop_range = p.use_reaction_event = True
    p.walk_action = walk   # the same clip again (Blender calls the update anyway): nothing resets
    assert p.use_walk_range and (p.walk_start, p.walk_end) == chosen[:2]
    other = walk.copy()
    other.name = "Other walk"
    p.walk_action = other
    w0, w1 = (int(round(x)) for x in other.frame_range)
    assert (p.walk_start, p.walk_end, p.use_walk_range) == (w0, w1, False)
    # The reaction's fields are the reaction clip's business: untouched by a new walk.
    assert (p.reaction_start, p.reaction_end, p.loop_start, p.loop_end) == chosen[2:]
    assert p.use_loop_range and p.use_reaction_event
    p.reaction_action = walk
    r0, r1 = (int(round(x)) for x in walk.frame_range)
    assert (p.reaction_start, p.reaction_end, p.loop_start, p.loop_end) == (r0, r1, r0, r1)
    assert not (p.use_reaction_range or p.use_loop_range or p.use_reaction_event)
    assert chosen != (w0, w1, r0, r1, r0, r1)


def test_ranges_in_seconds_show_and_set_the_same_frames(bl):
    """Ranges In: Seconds draws each range as seconds from its clip's first key (at the
    scene's rate); typing seconds sets the nearest frame, and the bake gets seconds that
    name the same frames."""
    bpy = bl.bpy
    sidebar = bl.sub("panels.sidebar")
    props = bl.sub("operators.props")
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    p = bpy.context.view_layer.objects.active.painanim
    fps = bl.sub("operators.scene").scene_fps(bpy.context.scene)
    f0 = int(round(p.reaction_action.frame_range[0]))
    p.use_reaction_range = True
    p.reaction_start, p.reaction_end = f0 + 400, f0 + int(round(28.0 * fps))
    frames = props.to_pain_settings(p, fps)
    assert frames.range_unit == "frames" and frames.reaction_range == (400, int(round(28.0 * fps)))
    shown = _draw_all(bpy, sidebar).props()
    assert "reaction_start" in shown and "reaction_start_seconds" not in shown
    p.range_unit = "seconds"
    shown = _draw_all(bpy, sidebar).props()
    assert {"reaction_start_seconds", "reaction_end_seconds", "walk_start_seconds"} <= set(shown)
    assert "reaction_start" not in shown
    assert _close(p.reaction_start_seconds, 400 / fps) and _close(p.reaction_end_seconds, 28.0)
    p.reaction_start_seconds = 19.8
    assert p.reaction_start == f0 + round(19.8 * fps)
    s = props.to_pain_settings(p, fps)
    assert s.range_unit == "seconds" and _close(s.reaction_range[0], round(19.8 * fps) / fps)
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    assert p.last_bake().hit_frame == round(s.reaction_range[0] * p.last_bake().fps)
    # and back: settings in seconds put the nearest frames in the fields
    props.from_pain_settings(p, s, reaction_frame0=f0, fps=fps)
    assert p.reaction_start == f0 + round(19.8 * fps) and p.range_unit == "seconds"


def _why(labels, lines=False):
    """The wrapped "Why: ..." lines of the events list, joined (or as they are)."""
    first = next(i for i, t in enumerate(labels) if t.startswith("Why: "))
    out = []
    for t in labels[first:]:
        if re.match(r"\d+: ", t):
            break
        out.append(t)
    return out if lines else " ".join(out)


def test_the_last_bake_lists_the_events_and_a_picked_one_is_baked(bl):
    """The Last Bake box lists the reaction's hits, pushes and falls by number (the one
    reacted to marked) and says why it was chosen; ticking Pick Event and giving another
    number bakes that one, and the box then says it was picked."""
    bpy = bl.bpy
    sidebar = bl.sub("panels.sidebar")
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    p = bpy.context.view_layer.objects.active.painanim
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    rep = p.last_bake()
    assert len(rep.events) >= 2 and rep.event is not None
    layout = _draw_all(bpy, sidebar)
    labels = layout.labels()
    assert f"Reaction Events ({len(rep.events)})" in labels
    listed = [t for t in labels if re.match(r"\d+: (hit|push|fall) at \d+\.\d s", t)]
    assert len(listed) == len(rep.events)
    chosen = next(n for n, ev in enumerate(rep.events) if ev.peak == rep.event.peak and ev.kind == rep.event.kind)
    assert _why(labels) == f"Why: {rep.event_reason}"
    assert all(len(t) <= sidebar.EVENT_LINE for t in _why(labels, lines=True))   # wrapped to the sidebar
    assert rep.loop_source in " ".join(labels)          # the Figures box names the loop's clip and span
    other = next(n for n, ev in enumerate(rep.events) if n != chosen and ev.kind in ("hit", "push"))
    p.use_reaction_event, p.reaction_event = True, other
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    picked = p.last_bake()
    assert (picked.event.peak, picked.event.kind) == (rep.events[other].peak, rep.events[other].kind)
    assert picked.event_reason == f"event {other} chosen in the settings"
    labels = _draw_all(bpy, sidebar).labels()
    assert _why(labels) == f"Why: event {other} chosen in the settings"
    assert any(t.startswith(f"Reacts to: {picked.event.kind}") for t in labels)
    p.reaction_event = len(rep.events)   # no such event: the bake says so and changes nothing
    with pytest.raises(RuntimeError, match=f"'reaction_event': {len(rep.events)} is not an event of the reaction "
                                           f"clip, which has {len(rep.events)}"):
        bpy.ops.painanim.bake_pain()
    assert p.last_bake().event_reason == picked.event_reason
