"""Startup script for the clicked UI test: runs INSIDE real Blender (with its window on Xvfb).

Started as ``blender --python ui_startup.py`` by ``ui_driver.py``.  It prepares the
session and then answers the driver's requests, so every check of "did the click do
its thing" is made from inside Blender, never from the picture alone:

* dismisses the splash (``show_splash`` off before the window opens), turns tooltips off
  (they would cover the panel in the screenshots) and never saves the preferences;
* opens the 3D View sidebar (``show_region_ui``) once the window is up, then writes
  ``ready.json`` in the exchange folder (``$PAINANIM_UI_DIR``);
* polls the exchange folder every 0.1 s for ``cmd-<n>.json`` and answers with
  ``resp-<n>.json`` (written to a temporary name, then renamed):
  ``geometry`` (window, the sidebar region, its active tab, UI scale, theme colours),
  ``state`` (objects, armatures, their actions and NLA tracks, exceptions seen, the
  window manager's history of finished operators),
  ``clipboard`` / ``clipboard_clear`` (identifying a hovered button by the Python
  command Blender copies for it with Ctrl+C), ``quit``;
* with ``$PAINANIM_UI_BREAK=painanim.bake_pain[:raise|:noop]`` (comma-separated) replaces
  those operators' ``execute`` with one that raises, or one that does nothing and says
  FINISHED: negative controls showing the click test catches a broken button.

Blender's Python exposes region rectangles but not panel, tab or button rectangles,
so the driver finds those on a screenshot and confirms them through these requests.
"""

import json
import os
import sys
import time
import traceback

import bpy

EXCHANGE = os.environ.get("PAINANIM_UI_DIR", "/tmp/painanim-ui")
BREAK = [s.strip() for s in os.environ.get("PAINANIM_UI_BREAK", "").split(",") if s.strip()]

_exceptions = []          # every exception Python printed (operator failures included)
_log = []
_state = {"ready": False, "ticks": 0, "broken": []}


def _note(msg):
    _log.append(f"{time.time():.3f} {msg}")
    print(f"[painanim-ui] {msg}", flush=True)


def _excepthook(etype, value, tb):
    # Blender prints an operator's exception through PyErr_Print, which calls this.
    _exceptions.append({"type": etype.__name__, "message": str(value),
                        "traceback": "".join(traceback.format_exception(etype, value, tb))[-4000:]})
    sys.__excepthook__(etype, value, tb)


sys.excepthook = _excepthook


def _write_json(name, data):
    path = os.path.join(EXCHANGE, name)
    tmp = path + ".tmp"
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1, default=str)
    os.replace(tmp, path)


def _prefs():
    p = bpy.context.preferences
    p.view.show_splash = False
    p.view.show_tooltips = False
    p.use_preferences_save = False


def _broken_execute(idname, mode):
    # Exactly (self, context): Blender sizes the call from the function's argument count,
    # so an extra (even defaulted) parameter would be passed garbage.
    if mode == "noop":
        def execute(self, context):
            return {"FINISHED"}  # "works", does nothing: only the effect check can tell
    else:
        def execute(self, context):
            raise RuntimeError(f"{idname} deliberately broken by PAINANIM_UI_BREAK")
    return execute


def _break_operators():
    """Make the listed operators raise (``idname`` or ``idname:raise``) or do nothing
    (``idname:noop``) in execute: the negative controls."""
    for item in BREAK:
        idname, _, mode = item.partition(":")
        mode = mode or "raise"
        if mode not in ("raise", "noop"):
            raise ValueError(f"PAINANIM_UI_BREAK: unknown mode {mode!r} in {item!r}")
        mod, _, name = idname.partition(".")
        cls_name = f"{mod.upper()}_OT_{name}"
        cls = bpy.types.Operator.bl_rna_get_subclass_py(cls_name)
        if cls is None:
            _note(f"cannot break {idname}: {cls_name} is not registered")
            continue
        cls.execute = _broken_execute(idname, mode)
        _state["broken"].append(item)
        _note(f"broke {idname} ({cls_name}.execute: {mode})")


def _main_window():
    wins = bpy.context.window_manager.windows
    return wins[0] if len(wins) else None


def _view3d_area(win):
    areas = [a for a in win.screen.areas if a.type == "VIEW_3D"]
    return max(areas, key=lambda a: a.width * a.height) if areas else None


def _rgba(c):
    return [round(float(v), 5) for v in c]


def _theme():
    ui = bpy.context.preferences.themes[0].user_interface
    out = {}
    for key in ("wcol_tab", "wcol_tool", "wcol_regular"):
        w = getattr(ui, key)
        out[key] = {k: _rgba(getattr(w, k)) for k in ("inner", "inner_sel", "outline", "text", "text_sel")}
    for key in ("panel_header", "panel_back", "panel_outline"):
        out[key] = _rgba(getattr(ui, key))
    return out


def _region_dict(r):
    d = {"type": r.type, "alignment": r.alignment, "x": r.x, "y": r.y, "width": r.width, "height": r.height}
    if r.type == "UI":
        d["active_panel_category"] = r.active_panel_category
    return d


def geometry():
    win = _main_window()
    area = _view3d_area(win)
    prefs = bpy.context.preferences
    sysp = prefs.system
    # U.widget_unit in Blender's C code: round(18 * scale_factor) + 2 * pixelsize.
    widget_unit = int(round(18.0 * sysp.ui_scale)) + 2 * int(sysp.pixel_size)
    sidebar = None
    regions = []
    if area is not None:
        for r in area.regions:
            regions.append(_region_dict(r))
            if r.type == "UI":
                sidebar = _region_dict(r)
    pain_panels = [
        {"idname": cls.bl_idname if hasattr(cls, "bl_idname") else cls.__name__, "label": cls.bl_label}
        for cls in bpy.types.Panel.__subclasses__()
        if getattr(cls, "bl_category", None) == "Pain" and getattr(cls, "bl_space_type", "") == "VIEW_3D"
        and getattr(cls, "is_registered", False)
    ]
    return {
        "window": {"x": win.x, "y": win.y, "width": win.width, "height": win.height},
        "area": None if area is None else {"x": area.x, "y": area.y, "width": area.width, "height": area.height},
        "regions": regions,
        "sidebar": sidebar,
        "ui_scale": sysp.ui_scale, "pixel_size": sysp.pixel_size, "dpi": sysp.dpi,
        "view_ui_scale": prefs.view.ui_scale, "widget_unit": widget_unit,
        "theme": _theme(),
        "pain_panels": pain_panels,
        "blender": bpy.app.version_string,
    }


def state():
    objs = []
    for ob in bpy.data.objects:
        d = {"name": ob.name, "type": ob.type}
        ad = ob.animation_data
        if ad is not None:
            d["action"] = ad.action.name if ad.action else None
            d["nla_tracks"] = [
                {"name": t.name, "mute": t.mute,
                 "strips": [{"name": s.name, "action": s.action.name if s.action else None,
                             "frame_start": s.frame_start, "frame_end": s.frame_end} for s in t.strips]}
                for t in ad.nla_tracks
            ]
        objs.append(d)
    active = bpy.context.view_layer.objects.active
    wm = bpy.context.window_manager
    ops = {}
    for cls in bpy.types.Operator.__subclasses__():
        idname = getattr(cls, "bl_idname", "")
        if idname.startswith("painanim.") and getattr(cls, "is_registered", False):
            ops[idname] = {"register": "REGISTER" in getattr(cls, "bl_options", set())}
    return {
        # Operators that FINISHED (only those with bl_options REGISTER are kept here).
        "history": [op.bl_idname for op in wm.operators],
        "painanim_operators": ops,
        "objects": objs,
        "armatures": [o["name"] for o in objs if o["type"] == "ARMATURE"],
        "active": active.name if active else None,
        "mode": active.mode if active else None,
        "actions": sorted(a.name for a in bpy.data.actions),
        "frame_range": [bpy.context.scene.frame_start, bpy.context.scene.frame_end],
        # Areas showing a file browser, in any window (Import opens one in a new window).
        "file_browsers": sum(1 for w in wm.windows for a in w.screen.areas if a.type == "FILE_BROWSER"),
        "exceptions": list(_exceptions),
        "broken": list(_state["broken"]),
        "ticks": _state["ticks"],
    }


def _metarig():
    """Add Rigify's human meta-rig (the artist's Add > Armature > Human) and import the
    shipped walk and reaction onto it with PainAnim's importer (Target: Active Armature),
    each picked as the rig's Walk / Reaction; the driver then clicks Bake."""
    import addon_utils

    addon_utils.enable("rigify", default_set=True)
    win = _main_window()
    area = _view3d_area(win)
    region = next(r for r in area.regions if r.type == "WINDOW")
    samples = os.environ["PAINANIM_SAMPLES"]
    with bpy.context.temp_override(window=win, area=area, region=region):
        if bpy.context.object is not None and bpy.context.object.mode != "OBJECT":
            bpy.ops.object.mode_set(mode="OBJECT")
        bpy.ops.object.select_all(action="DESELECT")
        bpy.ops.object.armature_human_metarig_add()
        ob = bpy.context.object
        ob.location.x += 2.0   # beside the samples' rig
        picked = {}
        for role, name in (("walk", "walk_cmu_131_01.bvh"), ("reaction", "reaction_boxing_hit_fall_getup.bvh")):
            action = f"metarig_{role}"
            res = bpy.ops.painanim.import_bvh(filepath=os.path.join(samples, name), target="ACTIVE",
                                              action_name=action)
            if res != {"FINISHED"}:
                raise RuntimeError(f"import of {name} onto the meta-rig returned {res}")
            picked[role] = bpy.data.actions[action]
        ob.painanim.walk_action = picked["walk"]
        ob.painanim.reaction_action = picked["reaction"]
    return {"object": ob.name, "bones": len(ob.data.bones), "actions": sorted(a.name for a in picked.values())}


def _handle(cmd):
    op = cmd.get("op")
    wm = bpy.context.window_manager
    if op == "geometry":
        return geometry()
    if op == "state":
        return state()
    if op == "clipboard":
        return {"clipboard": wm.clipboard}
    if op == "clipboard_clear":
        wm.clipboard = ""
        return {"clipboard": wm.clipboard}
    if op == "redraw":
        for win in wm.windows:
            for a in win.screen.areas:
                a.tag_redraw()
        return {}
    if op == "log":
        return {"log": _log[-200:]}
    if op == "metarig":
        return _metarig()
    if op == "quit":
        bpy.app.timers.register(_quit, first_interval=0.2)
        return {}
    raise ValueError(f"unknown request {op!r}")


def _quit():
    win = _main_window()
    with bpy.context.temp_override(window=win):
        bpy.ops.wm.quit_blender()


def _poll():
    _state["ticks"] += 1
    try:
        names = sorted(n for n in os.listdir(EXCHANGE) if n.startswith("cmd-") and n.endswith(".json"))
    except FileNotFoundError:
        return 0.1
    for name in names:
        path = os.path.join(EXCHANGE, name)
        try:
            with open(path) as f:
                cmd = json.load(f)
        except (OSError, ValueError):
            continue  # being written; the driver renames complete files in, so retry
        os.remove(path)
        resp_name = "resp-" + name[len("cmd-"):]
        try:
            _write_json(resp_name, {"ok": True, "result": _handle(cmd)})
        except Exception as exc:  # the driver must hear about it, not time out
            _write_json(resp_name, {"ok": False, "error": f"{type(exc).__name__}: {exc}",
                                    "traceback": traceback.format_exc()})
    return 0.1


def _setup():
    """Open the sidebar once the window is up; say ready when it has a size."""
    win = _main_window()
    if win is None or win.screen is None:
        return 0.2
    area = _view3d_area(win)
    if area is None:
        _write_json("ready.json", {"ok": False, "error": "no 3D View in the startup screen"})
        return None
    for a in win.screen.areas:
        if a.type == "VIEW_3D":
            a.spaces[0].show_region_ui = True
            a.tag_redraw()
    ui = next((r for r in area.regions if r.type == "UI"), None)
    if ui is None or ui.width <= 1 or ui.active_panel_category in ("", "UNSUPPORTED"):
        return 0.2  # not drawn yet
    _state["ready"] = True
    _write_json("ready.json", {"ok": True, "geometry": geometry(), "broken": _state["broken"]})
    _note("ready")
    bpy.app.timers.register(_poll, first_interval=0.1, persistent=True)
    return None


os.makedirs(EXCHANGE, exist_ok=True)
_prefs()
_break_operators()
bpy.app.timers.register(_setup, first_interval=0.5)
_note(f"startup script loaded (Blender {bpy.app.version_string}, exchange {EXCHANGE})")
