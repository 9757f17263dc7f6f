"""Import a BVH file as a new armature with a slotted action (the worker behind
``painanim.import_bvh``; callable from scripts with any ``report``).

The file is parsed by the numpy core (``painanim.bvh``), converted to Blender space
explicitly (``painanim.space.to_blender``: axes as options, scale given or guessed),
optionally resampled, and keyed through :mod:`.rig` and :mod:`.keys`.  Nothing in the scene changes
until the file has parsed; if anything fails later, what was created is removed.
"""

from __future__ import annotations

import os

import bpy

from ..painanim import bvh, pose, resample, space
from . import keys, scene
from .rig import MAX_NAME_BYTES, blender_names, build_armature, rig_from_armature

FPS_MODES = (
    ("KEEP", "One Key per Frame", "One key per BVH frame, whatever the scene's frame rate"),
    ("RESAMPLE", "Resample to Scene", "Resample the motion to the scene's frame rate (same duration)"),
    ("SET_SCENE", "Set Scene Rate", "Set the scene's frame rate to the file's and key every frame"),
)


def read_blender_motion(filepath, *, scale="AUTO", axis_forward="-Z", axis_up="Y", report=print):
    """Parse ``filepath`` and convert it to Blender space; returns ``(motion, scale, unit)``."""
    ch = bvh.read_channels(filepath, report=report)
    factor, unit = _scale_of(ch, scale)
    return space.to_blender(ch.to_motion(), factor, axis_forward, axis_up), factor, unit


def _fit_bone_names(ch, name, report):
    """Joint names too long for Blender bones (63 bytes) are clipped and kept unique, as
    Blender's importer ends up with; says which."""
    fitted = blender_names(ch.skeleton.names)
    changed = [(a, b) for a, b in zip(ch.skeleton.names, fitted) if a != b]
    if changed:
        ch.skeleton.names = fitted
        report({"WARNING"}, f"{name}: {len(changed)} joint names are longer than Blender's {MAX_NAME_BYTES}-byte "
                            f"limit and were shortened: " + ", ".join(b for _, b in changed[:6])
                            + (" ..." if len(changed) > 6 else ""))


def _scale_of(ch, scale):
    if scale == "AUTO":
        return space.guess_scale(ch.rest_motion())
    return float(scale), "given"


def load(context, filepath, *, scale="AUTO", axis_forward="-Z", axis_up="Y", frame_start=1,
         fps_mode="KEEP", action_name="", rotation_mode="NATIVE", update_scene_range=True,
         target=None, roles=None, target_roles=None, cyclic=False, channels=None, report=print):
    """Import ``filepath``; returns ``(object, action)``.

    Without ``target`` a new armature is built from the file.  With ``target`` (an
    armature object) the clip is put on it as a new slotted action: bones matched by
    exact name first, then by bone role (``roles`` / ``target_roles`` override single
    roles of the file's skeleton / the armature: dicts role -> bone name), retargeted so each bone
    follows the source's orientation change;
    unmatched bones are reported, never fatal; the armature's rest pose, actions and
    NLA are not touched.  ``scale`` is "AUTO" or metres per file unit; ``fps_mode``
    one of FPS_MODES; ``rotation_mode`` "NATIVE" (Euler in the file's channel order, as
    Blender's importer) or "QUATERNION"; ``cyclic`` loops the action (a Cycles modifier
    on every curve); ``channels`` the file already parsed (``painanim.bvh.read_channels``).
    Raises ``painanim.bvh.BvhError`` for a malformed file, before anything in the scene
    changes.
    """
    ch = channels if channels is not None else bvh.read_channels(filepath, report=report)
    name = bpy.path.display_name_from_filepath(os.fspath(filepath))
    if target is None:
        _fit_bone_names(ch, name, report)
    factor, unit = _scale_of(ch, scale)
    sc = context.scene
    motion = None
    if target is not None or fps_mode == "RESAMPLE":
        motion = space.to_blender(ch.to_motion(), factor, axis_forward, axis_up)
        if fps_mode == "RESAMPLE":
            motion = resample.resample(motion, scene.scene_fps(sc))
    if target is not None:
        return _load_onto(context, target, motion, name, filepath, frame_start=frame_start,
                          action_name=action_name, fps_mode=fps_mode, roles=roles, target_roles=target_roles,
                          update_scene_range=update_scene_range, cyclic=cyclic, report=report)
    created_ob = created_arm = created_action = None
    old = _frame_settings(sc)
    try:
        skeleton = (motion or space.to_blender(ch.rest_motion(), factor, axis_forward, axis_up)).skeleton
        ob, rig = build_armature(context, skeleton, name)
        created_ob, created_arm = ob, ob.data
        file_modes = {n: "QUATERNION" if rotation_mode == "QUATERNION" else (o or "XYZ")
                      for n, o in zip(skeleton.names, skeleton.rot_orders)}
        modes = [file_modes[n] for n in rig.skeleton.names]
        if motion is None:
            # One key per file frame: straight from the channel values (painanim.pose).
            in_rig = [rig.skeleton.names.index(n) for n in skeleton.names]
            locs, rots = pose.bone_channels(ch, space.axis_conversion(axis_forward, axis_up, "Y", "Z"), factor,
                                            rig.rest_q[in_rig], [file_modes[n] for n in skeleton.names])
            curves, values, groups = keys.pose_curves(
                rig.skeleton.names, [(in_rig[j], v) for j, v in locs],
                sorted(((in_rig[j], v) for j, v in rots), key=lambda item: item[0]), modes)
            action, _slot = keys.write_pose_curves(ob, rig, curves, values, groups, ch.num_frames,
                                                    action_name=action_name or name, frame_start=frame_start,
                                                    rotation_mode=modes, owned=False, handles=False)
            num_frames, fps = ch.num_frames, ch.fps
        else:
            action, _slot = keys.write_motion(ob, motion, rig, action_name=action_name or name,
                                               frame_start=frame_start, rotation_mode=modes, owned=False,
                                               handles=False)
            num_frames, fps = motion.num_frames, motion.fps
        created_action = action
        action["painanim_source"] = os.path.basename(os.fspath(filepath))
        if cyclic:
            keys.make_cyclic(action)
        if fps_mode == "SET_SCENE":
            scene.set_scene_fps(sc, fps)
        if update_scene_range:
            last = frame_start + num_frames - 1
            if sc.frame_end < last:
                sc.frame_end = last
    except Exception:
        _take_back(sc, old, [(created_ob, created_arm, created_action)])
        raise
    report({"INFO"}, f"Imported {name}: {len(skeleton)} bones, {num_frames} frames "
                     f"at {fps:.4g} fps, scale {factor:.4g} ({unit})")
    return ob, action


def load_files(context, paths, *, report=print, **options) -> list:
    """:func:`load` for several files (``options`` as for it); returns ``[(object, action)]``.

    All or nothing: every file is parsed before the scene changes (a malformed one
    raises ``BvhError`` naming it), and if an import fails after others went in, what
    this call made is removed again and the scene's frame rate and range come back.
    """
    paths = [os.fspath(p) for p in paths]
    parsed = [bvh.read_channels(path, report=report) for path in paths]
    sc = context.scene
    old = _frame_settings(sc)
    made = []
    try:
        for path, ch in zip(paths, parsed):
            made.append(load(context, path, channels=ch, report=report, **options))
    except Exception:
        target = options.get("target")
        _take_back(sc, old, [(None, None, action) if ob == target else (ob, ob.data, action)
                             for ob, action in made])
        raise
    return made


def _frame_settings(sc) -> tuple:
    return sc.render.fps, sc.render.fps_base, sc.frame_start, sc.frame_end


def _take_back(sc, frame_settings, made) -> None:
    """Remove what imports made (``(object, armature, action)``, None where one made
    none), newest first, and put the scene's frame rate and range back."""
    for ob, arm, action in reversed(made):
        if action is not None:
            bpy.data.actions.remove(action)
        if ob is not None:
            bpy.data.objects.remove(ob)
        if arm is not None:
            bpy.data.armatures.remove(arm)
    sc.render.fps, sc.render.fps_base, sc.frame_start, sc.frame_end = frame_settings


def parse_role_overrides(text: str) -> dict:
    """``"hand_r=RightHand, head=Head"`` -> ``{"hand_r": "RightHand", "head": "Head"}``."""
    out = {}
    for item in filter(None, (x.strip() for x in (text or "").split(","))):
        role, sep, bone = item.partition("=")
        if not sep or not role.strip():
            raise ValueError(f"role override {item!r}: expected role=bone")
        out[role.strip()] = bone.strip() or None
    return out


def _load_onto(context, ob, motion, name, filepath, *, frame_start, action_name, fps_mode, roles,
               target_roles, update_scene_range, cyclic, report):
    from ..painanim import retarget
    from ..painanim import roles as _roles

    if ob.type != "ARMATURE":
        raise ValueError(f"{ob.name!r} is not an armature")
    rig = rig_from_armature(ob)
    try:
        src_map = _roles.detect(motion.skeleton, roles or None)
        dst_map = _roles.detect(rig.skeleton, target_roles or None)
    except KeyError as exc:
        raise ValueError(f"role override: {exc.args[0]}") from None
    report({"INFO"}, f"Bone roles: {name} matched the {src_map.rig} map, {ob.name} the {dst_map.rig} map"
                     + (f"; no role for {', '.join(dst_map.unmapped[:10])}" if dst_map.unmapped else ""))
    on_rig = retarget.retarget(motion, rig.skeleton, source_roles=src_map, target_roles=dst_map,
                               target_up=rig.up, target_unit=rig.unit)
    unmatched = []
    for w in on_rig.warnings:
        if w.startswith(retarget.UNMATCHED_PREFIX):
            unmatched = w[len(retarget.UNMATCHED_PREFIX):].split(", ")
    sc = context.scene
    action, _slot = keys.write_motion(ob, on_rig, rig, action_name=action_name or name, frame_start=frame_start,
                                       rotation_mode="KEEP", assign=False, owned=False,
                                       handles=False)
    action["painanim_source"] = os.path.basename(os.fspath(filepath))
    if cyclic:
        keys.make_cyclic(action)
    if fps_mode == "SET_SCENE":
        scene.set_scene_fps(sc, motion.fps)
    if update_scene_range:
        sc.frame_end = max(sc.frame_end, frame_start + on_rig.num_frames - 1)
    if unmatched:
        report({"WARNING"}, f"{len(unmatched)} bones of {ob.name} have no match in {name} and keep their rest "
                            f"pose: {', '.join(unmatched[:12])}{' ...' if len(unmatched) > 12 else ''}")
    report({"INFO"}, f"Imported {name} onto {ob.name}: {on_rig.num_frames} frames as action {action.name}")
    return ob, action
