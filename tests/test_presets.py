"""Pain presets through Blender's preset system: the shipped ones are found where Blender
looks for presets, each sets every preset setting and gives a visibly different bake,
and a preset the user saves comes back after the settings were changed."""

import math
from pathlib import Path


def _presets(bl):
    return bl.sub("operators.presets")


def _apply(bpy, path):
    assert bpy.ops.script.execute_preset(filepath=str(path), menu_idname="PAINANIM_MT_pain_presets") == {"FINISHED"}


def _values(p, fields):
    return {name: getattr(p, name) for name in fields}


def test_shipped_presets_are_found_and_each_sets_every_preset_setting(bl):
    bpy = bl.bpy
    presets = _presets(bl)
    shipped = presets.shipped_presets()
    assert {f.stem for f in shipped} == {"default", "stoic", "dramatic", "long_pain", "quick_shake_off"}
    found = bpy.utils.preset_paths(presets.PRESET_SUBDIR)
    assert str(presets.SHIPPED_DIR) in found, "Blender's preset menu would not list the shipped presets"
    assert bpy.types.PAINANIM_MT_pain_presets.preset_subdir == presets.PRESET_SUBDIR
    arm = bpy.data.armatures.new("Rig")
    ob = bpy.data.objects.new("Rig", arm)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    p = ob.painanim
    rna = p.bl_rna.properties
    seen = {}
    for path in shipped:
        text = path.read_text()
        assigned = {line.split("=")[0].strip()[2:] for line in text.splitlines() if line.startswith("p.")}
        assert assigned == set(presets.PRESET_FIELDS), path.name
        for name in presets.PRESET_FIELDS:   # start from values no preset holds
            prop = rna[name]
            if prop.type == "FLOAT":
                setattr(p, name, prop.soft_max)
            elif prop.type == "BOOLEAN":
                setattr(p, name, True)
            elif prop.type == "ENUM":
                setattr(p, name, "linear")
        _apply(bpy, path)
        got = _values(p, presets.PRESET_FIELDS)
        for line in text.splitlines():
            if line.startswith("p."):
                name, value = (x.strip() for x in line[2:].split("=", 1))
                want = eval(value)
                assert got[name] == want or math.isclose(got[name], want, rel_tol=1e-6), (path.name, name)
        seen[path.stem] = tuple(sorted(got.items()))
        bl.sub("operators.props").to_pain_settings(p, 30.0)   # every preset gives valid settings
    assert len(set(seen.values())) == len(seen), "two presets are the same"
    default = dict(seen["default"])
    core = bl.sub("painanim.settings").PainSettings()
    for name in presets.PRESET_FIELDS:
        if hasattr(core, name) and getattr(core, name) is not None:
            want = getattr(core, name)
            assert default[name] == want or math.isclose(default[name], want, rel_tol=1e-6), name


def test_presets_give_visibly_different_bakes(bl):
    """How long the hurt loop lasts and when the hand arrives: the figures an artist sees."""
    bpy = bl.bpy
    presets = _presets(bl)
    assert bpy.ops.painanim.load_samples() == {"FINISHED"}
    p = bpy.context.view_layer.objects.active.painanim
    out = {}
    for path in presets.shipped_presets():
        _apply(bpy, path)
        assert bpy.ops.painanim.bake_pain() == {"FINISHED"}
        rep = p.last_bake()
        out[path.stem] = (rep.stage_seconds["hurt_loop"], rep.stage_seconds["hand_reach"],
                          rep.frames / rep.fps)
    loop = {k: v[0] for k, v in out.items()}
    assert loop["long_pain"] > loop["dramatic"] > loop["default"] > max(loop["stoic"], loop["quick_shake_off"])
    assert loop["long_pain"] > loop["default"] + 5.0
    total = {k: v[2] for k, v in out.items()}
    assert min(total, key=total.get) == "quick_shake_off" and max(total, key=total.get) == "long_pain"
    assert total["quick_shake_off"] < total["default"] - 2.0 and total["long_pain"] > total["default"] + 5.0
    reach = {k: v[1] for k, v in out.items()}
    assert reach["stoic"] > reach["quick_shake_off"]


def test_a_saved_preset_brings_the_settings_back_and_can_be_removed(bl):
    bpy = bl.bpy
    presets = _presets(bl)
    arm = bpy.data.armatures.new("Rig")
    ob = bpy.data.objects.new("Rig", arm)
    bpy.context.scene.collection.objects.link(ob)
    bpy.context.view_layer.objects.active = ob
    p = ob.painanim
    p.pain_strength, p.pain_decay, p.hand_curve = 1.7, 9.5, "sine"
    p.use_stationary_time, p.stationary_seconds = True, 6.0
    assert bpy.ops.painanim.pain_preset_add(name="My Ouch") == {"FINISHED"}
    path = Path(bpy.utils.preset_find("My_Ouch", presets.PRESET_SUBDIR))
    try:
        assert path.parent != presets.SHIPPED_DIR and path.name == "My_Ouch.py"
        saved = _values(p, presets.PRESET_FIELDS)
        _apply(bpy, presets.SHIPPED_DIR / "default.py")
        assert p.pain_strength == 1.0 and not p.use_stationary_time
        _apply(bpy, path)
        assert _values(p, presets.PRESET_FIELDS) == saved
        # The shipped presets cannot be removed; the user's can.
        bpy.types.PAINANIM_MT_pain_presets.bl_label = "Default"
        assert bpy.ops.painanim.pain_preset_add(remove_active=True) == {"CANCELLED"}
        assert (presets.SHIPPED_DIR / "default.py").exists()
        bpy.types.PAINANIM_MT_pain_presets.bl_label = "My Ouch"
        assert bpy.ops.painanim.pain_preset_add(remove_active=True) == {"FINISHED"}
        assert not path.exists()
    finally:
        path.unlink(missing_ok=True)
