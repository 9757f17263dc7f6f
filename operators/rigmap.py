"""The bone map: which bone of an armature plays each body role, shown and edited in the
sidebar, and saved as a rig map that later imports and bakes find (docs/design.md §10).

* ``Armature.painanim_bones`` holds the edited table (one row per role of
  ``painanim.roles.ROLES``); it starts empty and "Edit Bone Map" fills it from the
  detection, so the table shows what PainAnim found until the user changes it;
* "Save Rig Map" writes the table as a rig-map JSON, the format of
  ``painanim/rigmaps/*.json``, marked ``"user": true``, into the user's rig-map folder
  (:func:`user_rigmap_dir`); that folder is added to the rig maps
  (``roles.add_rigmap_dir``) when the extension starts and after each save, so any
  skeleton with all of the map's bones gets exactly those roles, in the panel, the
  importer and the bake;
* bones without a role are summed up in one line: the face and the fingers (bones below
  the head and the hands) in a count, the others by name (:func:`unused_bones`).
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import bpy
from bpy.props import CollectionProperty, StringProperty

from ..painanim import roles
from .rig import rig_from_armature

ENV_DIR = "PAINANIM_RIGMAP_DIR"
"""Environment variable naming another folder for saved rig maps (tests, studios)."""

_SIDES = {"l": "L", "r": "R"}


def user_rigmap_dir() -> Path:
    """The folder saved rig maps go to (made if missing): ``$PAINANIM_RIGMAP_DIR`` if set,
    else the extension's user folder ``rigmaps`` (``bpy.utils.extension_path_user``),
    else ``<user scripts>/painanim_rigmaps`` when not run as an extension."""
    if os.environ.get(ENV_DIR):
        path = Path(os.environ[ENV_DIR])
    else:
        package = __package__.rpartition(".")[0]
        try:
            path = Path(bpy.utils.extension_path_user(package, path="rigmaps", create=True))
        except (ValueError, KeyError):   # not loaded as an extension
            path = Path(bpy.utils.user_resource("SCRIPTS", path="painanim_rigmaps", create=True))
    path.mkdir(parents=True, exist_ok=True)
    return path


def role_title(role: str) -> str:
    """A role as an artist reads it, short enough for the sidebar: ``"upper_arm_l"`` ->
    ``"Upper Arm L"``, ``"spine_lower"`` -> ``"Spine Lower"``."""
    words = role.split("_")
    side = _SIDES.get(words[-1]) if len(words) > 1 else None
    return " ".join(w.capitalize() for w in (words[:-1] if side else words)) + (f" {side}" if side else "")


def unused_bones(skeleton, role_bones: dict) -> tuple:
    """``(face_and_fingers, others)``: the names of the bones of ``skeleton`` without a role
    in ``role_bones`` (role -> bone name), split into those below the head's or a hand's
    bone and the rest, in skeleton order.  Does not mutate its inputs."""
    below = set()
    for role in ("head", "hand_l", "hand_r"):
        name = role_bones.get(role)
        if name and name in skeleton.names:
            below.update(skeleton.descendants(skeleton.index(name)))
    taken = set(role_bones.values())
    free = [n for n in skeleton.names if n not in taken]
    face = [n for n in free if skeleton.index(n) in below]
    return face, [n for n in free if skeleton.index(n) not in below]


def unused_lines(face: list, others: list, *, limit: int = 4) -> list:
    """The bones without a role in at most two lines: "136 face and finger bones not
    used" (named when there are at most ``limit``), then the others, up to ``limit`` of
    them by name (0: counts only, which fit the sidebar) ([] when every bone has one)."""
    lines = []
    if face:
        named = f": {', '.join(face)}" if len(face) <= limit else ""
        lines.append(f"{len(face)} face and finger bone{'s' if len(face) != 1 else ''} not used{named}")
    if others:
        shown = ", ".join(others[:limit]) + (f" and {len(others) - limit} more" if len(others) > limit else "")
        lines.append(f"{len(others)} other bone{'s' if len(others) != 1 else ''} not used"
                     + (f": {shown}" if limit else ""))
    return lines


def unmatched_report(skeleton, rolemap, unmatched: list, ob_name: str, clip: str) -> tuple:
    """The import's one line about the armature's bones the clip does not move:
    ``(level, text)``, a WARNING only when a bone outside the face and fingers is among
    them ("INFO" otherwise: a rig's face is never in a body clip)."""
    face, _others = unused_bones(skeleton, rolemap.roles)
    face_set = set(face)
    in_face = [n for n in unmatched if n in face_set]
    rest = [n for n in unmatched if n not in face_set]
    what = " and ".join(line.replace(" not used", "") for line in unused_lines(in_face, rest))
    level = "WARNING" if rest else "INFO"
    return level, (f"{ob_name}: no match in {clip} for {what}; they keep their rest pose (see Bone Map in the "
                   f"Pain tab)")


_DETECTED = {}


def detected(ob):
    """``(skeleton, RoleMap)`` of armature ``ob`` as the rig maps see it now (remembered per
    bone names for redraws); raises ValueError when the armature cannot be read."""
    bones = ob.data.bones
    key = (ob.data.as_pointer(), tuple(b.name for b in bones), tuple(b.parent.name if b.parent else "" for b in bones))
    if key not in _DETECTED:
        if len(_DETECTED) > 16:
            _DETECTED.clear()
        rig = rig_from_armature(ob, single_root=False)
        _DETECTED[key] = (rig.skeleton, roles.detect(rig.skeleton))
    return _DETECTED[key]


def table(ob) -> dict:
    """role -> bone name (or "") the bone map shows: the edited table if there is one,
    else the detection.  ValueError when the armature cannot be read."""
    rows = ob.data.painanim_bones.roles
    if len(rows):
        return {r.role: r.bone for r in rows}
    _skel, rm = detected(ob)
    return {role: rm.roles.get(role, "") for role in roles.ROLES}


def map_data(ob, name: str) -> dict:
    """The rig map (JSON data, the shipped maps' format) of ``ob``'s bone map, called
    ``name``.  ValueError when no bone has a role or one bone has two."""
    mapping = {role: [bone] for role, bone in table(ob).items() if bone and bone in ob.data.bones}
    owner = {}
    for role, (bone,) in mapping.items():
        if bone in owner:
            raise ValueError(f"{bone!r} plays both {role_title(owner[bone])} and {role_title(role)}; a bone plays "
                             f"one role")
        owner[bone] = role
    if not mapping:
        raise ValueError(f"no bone of {ob.name!r} has a role; nothing to save")
    slug = re.sub(r"[^A-Za-z0-9]+", "_", name).strip("_").lower() or "rig"
    return {"rig": f"user_{slug}", "priority": 0, "user": True, "title": f"{name} (saved from {ob.name})",
            "prefixes": [], "variants": [{"name": slug, "roles": mapping}]}


def save_map(ob, name: str, folder: Path = None) -> Path:
    """Write ``ob``'s bone map as ``<folder>/<name>.json`` (the user's rig-map folder by
    default), make it one of the rig maps and return its path."""
    data = map_data(ob, name)
    folder = Path(folder) if folder is not None else user_rigmap_dir()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{data['variants'][0]['name']}.json"
    path.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    roles.add_rigmap_dir(folder)
    _DETECTED.clear()
    return path


def _armature(context):
    ob = context.active_object
    return ob if ob is not None and ob.type == "ARMATURE" else None


class PAINANIM_PG_role_bone(bpy.types.PropertyGroup):
    """One row of the bone map: a body role and the bone playing it"""

    role: StringProperty(name="Role", description="Body part PainAnim needs to find on the armature")
    bone: StringProperty(name="Bone", description="Bone that plays this body part (empty: none)")


class PAINANIM_PG_bone_map(bpy.types.PropertyGroup):
    """The edited bone map of an armature"""

    roles: CollectionProperty(type=PAINANIM_PG_role_bone, name="Roles",
                              description="The body parts and the bone each uses")


class PAINANIM_OT_edit_bone_map(bpy.types.Operator):
    """Make the bone map editable, starting from the bones PainAnim found"""

    bl_idname = "painanim.edit_bone_map"
    bl_label = "Edit Bone Map"
    bl_options = {"REGISTER", "UNDO"}

    @classmethod
    def poll(cls, context):
        return _armature(context) is not None

    def execute(self, context):
        ob = _armature(context)
        try:
            _skel, rm = detected(ob)
        except ValueError as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        rows = ob.data.painanim_bones.roles
        rows.clear()
        for role in roles.ROLES:
            row = rows.add()
            row.role, row.bone = role, rm.roles.get(role, "")
        return {"FINISHED"}


class PAINANIM_OT_save_rig_map(bpy.types.Operator):
    """Save the bone map as a rig map: any armature with these bone names gets these roles
    in later imports and bakes"""

    bl_idname = "painanim.save_rig_map"
    bl_label = "Save Rig Map"
    bl_options = {"REGISTER"}

    name: StringProperty(name="Name", description="Name of the rig map (empty: the armature's name)")

    @classmethod
    def poll(cls, context):
        return _armature(context) is not None

    def invoke(self, context, event):
        if not self.name:
            self.name = _armature(context).name
        return context.window_manager.invoke_props_dialog(self)

    def execute(self, context):
        ob = _armature(context)
        try:
            path = save_map(ob, self.name or ob.name)
        except (ValueError, OSError) as exc:
            self.report({"ERROR"}, str(exc))
            return {"CANCELLED"}
        wanted = {role: bone for role, bone in table(ob).items() if bone}
        _skel, rm = detected(ob)
        lost = [role_title(r) for r, bone in wanted.items() if rm.roles.get(r) != bone]
        if lost:
            self.report({"WARNING"}, f"Saved {path.stem}, but on {ob.name} these roles do not hold (a role's bone must "
                                     f"lie below the bone of the role above it): {', '.join(lost)}")
        else:
            self.report({"INFO"}, f"Saved the rig map {path.stem} to {path}")
        return {"FINISHED"}


classes = (PAINANIM_PG_role_bone, PAINANIM_PG_bone_map, PAINANIM_OT_edit_bone_map, PAINANIM_OT_save_rig_map)


def register():
    for cls in classes:
        bpy.utils.register_class(cls)
    bpy.types.Armature.painanim_bones = bpy.props.PointerProperty(type=PAINANIM_PG_bone_map)
    try:
        roles.add_rigmap_dir(user_rigmap_dir())
    except OSError as exc:
        print(f"PainAnim: no folder for saved rig maps ({exc})")


def unregister():
    del bpy.types.Armature.painanim_bones
    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
