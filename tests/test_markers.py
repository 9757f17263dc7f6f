"""Stages on the timeline: a bake puts one owned marker per stage, Clear takes exactly
those away, and a click on a stage in the panel goes to its first frame."""

from types import MethodType, SimpleNamespace

from recording_layout import RecordingLayout


def _bake(bl):
    bpy = bl.bpy
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    ob = bpy.context.view_layer.objects.active
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    return ob


def _markers(scene):
    return sorted((m.name, m.frame) for m in scene.timeline_markers)


def test_bake_marks_every_stage_and_clear_removes_only_those(bl):
    bpy = bl.bpy
    sc = bpy.context.scene
    sc.timeline_markers.new("my key pose", frame=40)
    sc.timeline_markers.new("PainAnim: impact", frame=3)   # a user's marker with our name, elsewhere
    user = _markers(sc)
    ob = _bake(bl)
    stages = [(st.name, st.frame_start) for st in ob.painanim.stages]
    assert {"approach", "impact", "hurt_loop", "recovery", "return"} <= {n for n, _ in stages}
    made = sorted(set(_markers(sc)) - set(user))
    assert made == sorted((f"PainAnim: {n.replace('_', ' ')}", f) for n, f in stages)
    impact = dict(stages)["impact"]
    assert ("PainAnim: impact", impact) in made and impact != 3

    # A second bake replaces the markers: one set, never two.
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    assert sorted(set(_markers(sc)) - set(user)) == made
    assert len(sc.timeline_markers) == len(user) + len(made)

    # A marker of ours the user moved is theirs now.
    moved = next(m for m in sc.timeline_markers if m.name == "PainAnim: recovery")
    moved.frame += 5
    assert bpy.ops.painanim.clear_pain() == {"FINISHED"}
    assert _markers(sc) == sorted(user + [("PainAnim: recovery", moved.frame)])
    assert "painanim_markers" not in ob


def test_clicking_a_stage_goes_to_its_first_frame(bl):
    bpy = bl.bpy
    ob = _bake(bl)
    sidebar = bl.sub("panels.sidebar")
    layout = RecordingLayout(bpy)
    panel = SimpleNamespace(layout=layout)
    panel.draw_settings = MethodType(sidebar.PAINANIM_PT_bake.draw_settings, panel)
    sidebar.PAINANIM_PT_bake.draw(panel, bpy.context)
    jumps = [props.values for kind, props, name in layout.log if name == "painanim.jump_to_stage"]
    assert [(j["stage"], j["frame"]) for j in jumps] == [(st.name, st.frame_start) for st in ob.painanim.stages]
    sc = bpy.context.scene
    for j in jumps:
        assert bpy.ops.painanim.jump_to_stage(frame=j["frame"]) == {"FINISHED"}
        assert sc.frame_current == j["frame"]
    desc = bpy.types.PAINANIM_OT_jump_to_stage.description(bpy.context, SimpleNamespace(frame=12, stage="hurt_loop"))
    assert desc == "Go to frame 12, where the hurt loop starts"
