"""Load samples, Bake and Clear in real Blender 5.2, as the sidebar's buttons run them.

``painanim.load_samples`` must give one demo armature carrying every sample clip as
an action; ``painanim.bake_pain`` must lay the pain timeline out as NLA tracks named
"PainAnim: <stage>" (the core's stage names, plus "hand"), whose evaluated pose is
finite and human-sized over the whole baked range and differs from the walk where the
hit happens; baking again replaces the tracks; ``painanim.clear_pain`` removes exactly
PainAnim's tracks.  Missing operators fail these tests.
"""

import importlib

import numpy as np
import pytest
from conftest import MODULE, TOL, evaluated_heads, require_operator, sample_files

PREFIX = "PainAnim: "


def _armatures(bpy):
    return [o for o in bpy.data.objects if o.type == "ARMATURE"]


def _pain_tracks(ob):
    ad = ob.animation_data
    return [t for t in ad.nla_tracks if t.name.startswith(PREFIX)] if ad else []


def _load(bpy):
    require_operator(bpy, "painanim.load_samples")
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    arms = _armatures(bpy)
    assert len(arms) == 1, f"Load samples must build one demo armature, got {[o.name for o in arms]}"
    ob = arms[0]
    assert bpy.context.view_layer.objects.active == ob, "the demo armature must be active for Bake"
    return ob


def _bake(bpy):
    ob = _load(bpy)
    require_operator(bpy, "painanim.bake_pain")
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    return ob


def test_load_samples_builds_one_demo_armature(bpy):
    ob = _load(bpy)
    sources = {a.get("painanim_source") for a in bpy.data.actions}
    for clip in sample_files():
        assert clip.name in sources, f"no action from {clip.name}; actions: {[a.name for a in bpy.data.actions]}"
    props = ob.painanim
    assert props.walk_action is not None and props.reaction_action is not None
    assert props.walk_action != props.reaction_action
    assert _pain_tracks(ob) == [], "Load samples must not bake"


def test_bake_makes_stage_tracks(bpy, core):
    ob = _bake(bpy)
    tracks = _pain_tracks(ob)
    assert tracks, f"no '{PREFIX}...' NLA tracks after Bake: {[t.name for t in ob.animation_data.nla_tracks]}"
    allowed = set(core.pipeline.BODY_STAGES) | {"hand", "pain"}
    names = [t.name[len(PREFIX):] for t in tracks]
    assert set(names) <= allowed, names
    assert len(names) == len(set(names)), f"duplicate tracks {names}"
    for t in tracks:
        assert len(t.strips) >= 1 and all(s.action is not None for s in t.strips), t.name
    body = [n for n in names if n in core.pipeline.BODY_STAGES]
    assert body == [s for s in core.pipeline.BODY_STAGES if s in body], f"stage tracks out of order: {names}"
    stored = [st.name for st in ob.painanim.stages]
    assert set(body) <= set(stored), (body, stored)
    print(f"tracks: {names}")


def test_baked_pose_is_sane_over_the_whole_range(bpy, core):
    ob = _bake(bpy)
    lo = min(int(s.frame_start) for t in _pain_tracks(ob) for s in t.strips)
    hi = max(int(s.frame_end) for t in _pain_tracks(ob) for s in t.strips)
    assert bpy.context.scene.frame_end >= hi, "the scene range must cover the bake"
    names = [b.name for b in ob.data.bones]
    frames = np.unique(np.linspace(lo, hi, 60).round().astype(int))
    heads = evaluated_heads(bpy, ob, frames, names)
    assert np.isfinite(heads).all()
    height = heads[..., 2].max(axis=1) - heads[..., 2].min(axis=1)
    assert (height < 2.5).all() and height.max() > 1.0, f"figure heights {height.min():.2f}..{height.max():.2f} m"
    # The baked timeline is not the walk: with PainAnim's tracks muted the pose differs.
    for t in _pain_tracks(ob):
        t.mute = True
    muted = evaluated_heads(bpy, ob, frames, names)
    for t in _pain_tracks(ob):
        t.mute = False
    assert np.abs(muted - heads).max() > 0.05, "Bake's tracks do not change the pose"


def test_evaluated_nla_is_the_computed_timeline(bpy, core):
    """Blender 5.2's NLA evaluation of the baked tracks gives the bake's own result.

    The bake worker (what Bake runs) returns the PainResult it wrote; with every track
    on, the depsgraph's pose at scene frame 1 + i must be ``result.motion`` frame i.
    """
    ob = _load(bpy)
    bake = importlib.import_module(f"{MODULE}.operators.bake")
    p = ob.painanim
    result = bake.bake_pain(bpy.context, ob, p.walk_action, p.reaction_action, frame_start=1)
    assert _pain_tracks(ob), "the bake worker wrote no tracks"
    m = result.motion
    idx = np.unique(np.linspace(0, m.num_frames - 1, 90).round().astype(int))
    heads = evaluated_heads(bpy, ob, idx + 1, list(m.skeleton.names))
    mw = np.array(ob.matrix_world)
    expected = m.world_positions()[idx] @ mw[:3, :3].T + mw[:3, 3]
    err = np.abs(heads - expected).max(axis=(1, 2))
    limit = TOL * m.figure_height()
    worst = int(np.argmax(err))
    print(f"{m.num_frames} frames, {len(idx)} checked: max error {err.max():.2e} m at frame {idx[worst] + 1} "
          f"(limit {limit:.2e})")
    assert err.max() <= limit, f"evaluated pose differs from the bake by {err.max():.3g} m at frame {idx[worst] + 1}"


def test_bake_twice_replaces_tracks(bpy):
    ob = _bake(bpy)
    first = [t.name for t in _pain_tracks(ob)]
    assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
    assert [t.name for t in _pain_tracks(ob)] == first


def test_clear_removes_only_painanim_tracks(bpy):
    ob = _bake(bpy)
    require_operator(bpy, "painanim.clear_pain")
    others = [t.name for t in ob.animation_data.nla_tracks if not t.name.startswith(PREFIX)]
    actions = {a.name for a in (ob.painanim.walk_action, ob.painanim.reaction_action)}
    assert bpy.ops.painanim.clear_pain() == {"FINISHED"}
    assert _pain_tracks(ob) == []
    assert [t.name for t in ob.animation_data.nla_tracks] == others
    assert actions <= {a.name for a in bpy.data.actions}, "Clear must keep the source clips"


def test_bake_without_armature_is_refused(bpy):
    require_operator(bpy, "painanim.bake_pain")
    bpy.ops.mesh.primitive_cube_add()
    with pytest.raises(RuntimeError):
        bpy.ops.painanim.bake_pain()
    assert _armatures(bpy) == []


def test_the_other_operators_run(bpy):
    """Blend Clips, Partial Blend, Build Hurt Loop and Set Impact from Cursor in 5.2."""
    ob = _load(bpy)
    p = ob.painanim
    walk, reac = p.walk_action.name, p.reaction_action.name
    for op in ("painanim.blend_clips", "painanim.partial_blend", "painanim.build_hurt_loop",
               "painanim.set_impact_from_cursor"):
        require_operator(bpy, op)
    assert bpy.ops.painanim.blend_clips(action_a=walk, action_b=reac, frame_a=60, frame_b=600, blend_frames=10,
                                        result_name="rb blend") == {"FINISHED"}
    assert bpy.ops.painanim.partial_blend(action_a=walk, action_b=reac, regions={"right_arm"},
                                          result_name="rb partial") == {"FINISHED"}
    assert bpy.ops.painanim.build_hurt_loop(seconds=4.0, seed=1, result_name="rb loop") == {"FINISHED"}
    fps = bpy.context.scene.render.fps / bpy.context.scene.render.fps_base   # Load Samples keeps the scene's rate
    for name, frames in (("rb loop", round(4.0 * fps)),):
        act = bpy.data.actions[name]
        assert int(act.frame_range[1] - act.frame_range[0]) + 1 == frames
    assert "rb blend" in bpy.data.actions and "rb partial" in bpy.data.actions
    bpy.context.scene.frame_set(1)
    head = ob.pose.bones["Head"]
    bpy.context.scene.cursor.location = ob.matrix_world @ head.head
    assert bpy.ops.painanim.set_impact_from_cursor() == {"FINISHED"}
    assert p.use_impact_point and p.impact_bone == "Head"
    assert np.linalg.norm(np.array(p.impact_point)) < 1e-4
