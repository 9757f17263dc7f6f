"""Import a BVH file as a new armature with a slotted action (the worker behind
``painanim.import_bvh``; callable from scripts with any ``report``).

The file is parsed by the numpy core (``painanim.bvh``), converted to Blender space
explicitly (``painanim.space.to_blender``: axes as options, scale given or guessed),
optionally resampled, and keyed through :mod:`.rig` and :mod:`.keys`.  Nothing in the scene changes
until the file has parsed and passed the checks of docs/design.md §11 (coordinates
finite and within 100 km at the chosen scale, frames inside Blender's range, a scene
rate Blender can hold, a resampled result within ``painanim.resample``'s budget, every
key finite before it is written); if anything fails later, what was created is removed
and the scene's frame rate and range, active object, selection and mode come back.
"""

from __future__ import annotations

import os

import bpy

import numpy as np

from ..painanim import bvh, pose, resample, space
from ..painanim.motion import reorder_joints
from . import control_rig, keys, nla, rigmap, scene
from .rig import MAX_NAME_BYTES, blender_names, build_armature, rig_from_armature

FPS_MODES = (
    ("RESAMPLE", "Resample to Scene", "Resample the motion to the scene's frame rate: it plays in real time "
                                      "(same duration) at any scene rate"),
    ("KEEP", "One Key per Frame", "One key per BVH frame, whatever the scene's frame rate (a 120 fps file plays "
                                  "5x slower in a 24 fps scene)"),
    ("SET_SCENE", "Set Scene Rate", "Set the scene's frame rate to the file's and key every frame"),
)
FPS_MODE_DEFAULT = "RESAMPLE"
# The custom property on an imported action holding the rate its keys were made for
# (one key per scene frame plays in real time at this rate), and the file's own rate.
CLIP_FPS_KEY = "painanim_clip_fps"
SOURCE_FPS_KEY = "painanim_source_fps"
# Rates this close (relative) are the same: BVH frame times are rounded (0.008333 s is
# 120.005 fps), and 5e-4 drifts by one frame in 2,000.
RATE_TOLERANCE = 5e-4


def same_rate(a: float, b: float) -> bool:
    """Whether frame rates ``a`` and ``b`` (fps) are the same within RATE_TOLERANCE."""
    return abs(a - b) <= RATE_TOLERANCE * max(abs(a), abs(b))


def rate_warning(action, scene_rate: float):
    """A sentence naming ``action`` when its keys were made for a frame rate other than
    ``scene_rate`` (so it plays, and bakes, faster or slower than real time), else None.
    Actions without the stored rate (not imported by PainAnim) give None.  Reads only."""
    clip = action.get(CLIP_FPS_KEY) if action is not None else None
    if clip is None or not clip > 0 or same_rate(float(clip), scene_rate):
        return None
    speed = scene_rate / float(clip)
    how = f"{1 / speed:.2f}x slower" if speed < 1 else f"{speed:.2f}x faster"
    return (f"{action.name}: its keys are {float(clip):.4g} fps motion, one per frame, and the scene plays at "
            f"{scene_rate:.4g} fps: it plays and bakes {how} than real time (re-import it with Frame Rate: "
            f"Resample to Scene)")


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


# What an import may make (docs/design.md §11): coordinates and key values that stay
# finite and meaningful in Blender's float32 keys, frames inside Blender's frame range,
# a scene rate Blender can hold, and resampled results within painanim.resample's budget.
MAX_COORDINATE_M = 1e5          # any bone head or location, metres (100 km)
MAX_ANGLE_DEG = 1e7             # a rotation channel of the file, degrees
MAX_KEY_VALUE = 1e7             # any key written (metres, radians, quaternion parts)
LAST_FRAME = 1_048_574          # Blender's frame range is -LAST_FRAME..LAST_FRAME
SCENE_FPS_RANGE = (1e-3, 32767.0)


def check_clip(ch, factor, unit, name) -> None:
    """ValueError with the reason unless the parsed file ``ch`` scaled by ``factor``
    (metres per file unit) keeps every coordinate finite and within MAX_COORDINATE_M
    and every rotation channel within MAX_ANGLE_DEG, and its frame rate is a positive
    finite number.  Pure: nothing in Blender is touched, ``ch`` is not changed."""
    if not (0 < factor < np.inf):
        raise ValueError(f"{name}: scale {factor:.4g} ({unit}) is not a positive finite number")
    if not (0 < ch.fps < np.inf):
        raise ValueError(f"{name}: frame rate {ch.fps:.4g} fps is not a positive finite number")
    skel = ch.skeleton
    parts = [("OFFSET", np.abs(skel.offsets)), ("End Site", np.abs(np.nan_to_num(skel.end_sites)))]
    pos_cols = [c for pos, _rot in ch.joint_columns() for c in pos if c >= 0]
    rot_cols = [c for _pos, rot in ch.joint_columns() for c in rot if c >= 0]
    if pos_cols:
        parts.append(("position channel", np.abs(ch.values[:, pos_cols])))
    with np.errstate(all="ignore"):
        for what, values in parts:
            biggest = float(values.max(initial=0.0))
            if not biggest * factor <= MAX_COORDINATE_M:
                raise ValueError(f"{name}: a{'n' if what[0] in 'OE' else ''} {what} of {biggest:.4g} file units at "
                                 f"scale {factor:.4g} ({unit}) is {biggest * factor:.4g} m; coordinates must "
                                 f"stay within {MAX_COORDINATE_M:.0e} m (set the Scale Factor)")
        biggest = float(np.abs(ch.values[:, rot_cols]).max(initial=0.0)) if rot_cols else 0.0
    if not biggest <= MAX_ANGLE_DEG:
        raise ValueError(f"{name}: a rotation channel of {biggest:.4g} degrees; at most {MAX_ANGLE_DEG:.0e}")


def check_frames(name, num_frames, frame_start, fps=None) -> None:
    """ValueError unless frames ``frame_start .. frame_start + num_frames - 1`` are inside
    Blender's frame range, and ``fps`` (the rate Set Scene Rate would set, if given) is
    one a scene can hold."""
    last = frame_start + num_frames - 1
    if not (-LAST_FRAME <= frame_start and last <= LAST_FRAME):
        raise ValueError(f"{name}: {num_frames:,} frames from frame {frame_start} end at frame {last:,}, "
                         f"after Blender's last frame {LAST_FRAME:,}")
    lo, hi = SCENE_FPS_RANGE
    if fps is not None and not lo <= fps <= hi:
        raise ValueError(f"{name}: the file's rate {fps:.4g} fps is outside what a scene can be set to "
                         f"({lo:g} .. {hi:g} fps); use One Key per Frame or Resample to Scene")


def check_keys(name, curves, values) -> None:
    """ValueError naming the curve unless every value of ``values`` (one array per curve
    of ``curves``, as for ``keys.write_curves``) is finite and within MAX_KEY_VALUE:
    no NaN or inf ever goes into an action."""
    for (path, index), col in zip(curves, values):
        col = np.asarray(col)
        with np.errstate(all="ignore"):
            ok = bool(np.all(np.abs(col) <= MAX_KEY_VALUE))
        if not ok:
            bad = col[~(np.abs(col) <= MAX_KEY_VALUE)][0]
            raise ValueError(f"{name}: the import would key {path}[{index}] = {bad:.4g}; keys must be finite "
                             f"and within {MAX_KEY_VALUE:.0e}")


def _prepare(ch, name, *, scale, axis_forward, axis_up, fps_mode, scene_rate, frame_start, motion_needed):
    """Everything an import computes before it touches Blender, checked: returns
    ``(factor, unit, motion or None, num_frames, fps)``; ValueError with the reason."""
    factor, unit = _scale_of(ch, scale)
    check_clip(ch, factor, unit, name)
    motion = None
    num_frames, fps = ch.num_frames, ch.fps
    # A file already at the scene's rate is keyed as it is (no resampling round trip).
    resampling = fps_mode == "RESAMPLE" and not same_rate(ch.fps, scene_rate)
    if motion_needed or resampling:
        motion = space.to_blender(ch.to_motion(), factor, axis_forward, axis_up)
        if resampling:
            try:
                resample.resampled_frames(motion.num_frames, motion.fps, scene_rate, len(motion.skeleton))
            except ValueError as exc:
                raise ValueError(f"{name}: {exc}; use One Key per Frame") from None
            motion = resample.resample(motion, scene_rate)
        num_frames, fps = motion.num_frames, motion.fps
    check_frames(name, num_frames, frame_start, ch.fps if fps_mode == "SET_SCENE" else None)
    return factor, unit, motion, num_frames, fps


def load(context, filepath, *, scale="AUTO", axis_forward="-Z", axis_up="Y", frame_start=1,
         fps_mode="KEEP", action_name="", rotation_mode="NATIVE", update_scene_range=True,
         target=None, roles=None, target_roles=None, cyclic=False, channels=None, report=print):
    """Import ``filepath``; returns ``(object, action)``.

    Without ``target`` a new armature is built from the file.  With ``target`` (an
    armature object) the clip is put on it as a new slotted action: bones matched by
    exact name first, then by bone role (``roles`` / ``target_roles`` override single
    roles of the file's skeleton / the armature: dicts role -> bone name), retargeted so each bone
    follows the source's orientation change;
    unmatched bones are reported, never fatal; the new action becomes the active one
    only when the armature plays no action and no PainAnim bake, else it gets a fake
    user (:func:`.nla.keep_action`), so it is never lost on save; the armature's rest
    pose, other actions and NLA are not touched.  ``scale`` is "AUTO" or metres per file unit; ``fps_mode``
    one of FPS_MODES; ``rotation_mode`` "NATIVE" (Euler in the file's channel order, as
    Blender's importer) or "QUATERNION"; ``cyclic`` loops the action (a Cycles modifier
    on every curve); ``channels`` the file already parsed (``painanim.bvh.read_channels``).
    Raises ``painanim.bvh.BvhError`` for a malformed file and ValueError for one that
    cannot be imported (:func:`check_clip`, :func:`check_frames`, the resampling budget,
    non-finite keys, retargeting); either way the scene is as it was.
    """
    ch = channels if channels is not None else bvh.read_channels(filepath, report=report)
    name = bpy.path.display_name_from_filepath(os.fspath(filepath))
    if target is None:
        _fit_bone_names(ch, name, report)
    sc = context.scene
    factor, unit, motion, num_frames, fps = _prepare(
        ch, name, scale=scale, axis_forward=axis_forward, axis_up=axis_up, fps_mode=fps_mode,
        scene_rate=scene.scene_fps(sc), frame_start=frame_start, motion_needed=target is not None)
    if target is not None:
        return _load_onto(context, target, motion, name, filepath, frame_start=frame_start,
                          action_name=action_name, fps_mode=fps_mode, roles=roles, target_roles=target_roles,
                          update_scene_range=update_scene_range, cyclic=cyclic, source_fps=ch.fps, report=report)
    state = SceneState(context)
    made = [None, None, None]
    try:
        skeleton = (motion or space.to_blender(ch.rest_motion(), factor, axis_forward, axis_up)).skeleton
        ob, rig = build_armature(context, skeleton, name)
        made[:2] = ob, ob.data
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
        else:
            if motion.skeleton.names != rig.skeleton.names:
                motion = reorder_joints(motion, rig.skeleton.names)
            curves, values, groups = keys.pose_channels(motion, rig, rotation_mode=modes)
        check_keys(name, curves, values)
        action, _slot = keys.write_pose_curves(ob, rig, curves, values, groups, num_frames,
                                                action_name=action_name or name, frame_start=frame_start,
                                                rotation_mode=modes, owned=False, handles=False)
        made[2] = action
        _finish(sc, action, filepath, frame_start, num_frames, fps_mode, fps, cyclic, update_scene_range, ch.fps)
    except Exception:
        state.restore(context, [tuple(made)])
        raise
    report({"INFO"}, f"Imported {name}: {len(skeleton)} bones, {num_frames} frames "
                     f"at {fps:.4g} fps, scale {factor:.4g} ({unit})")
    _warn_rate(action, sc, report)
    return ob, action


def _warn_rate(action, sc, report) -> None:
    """A WARNING when ``action`` does not play in real time in scene ``sc``."""
    why = rate_warning(action, scene.scene_fps(sc))
    if why is not None:
        report({"WARNING"}, why)


def _finish(sc, action, filepath, frame_start, num_frames, fps_mode, fps, cyclic, update_scene_range,
            source_fps) -> None:
    """What every import does after its keys are written: the source name and the rates
    (``fps`` the keys', ``source_fps`` the file's), Loop, the scene's rate (Set Scene
    Rate) and end frame (Extend Scene Range)."""
    action["painanim_source"] = os.path.basename(os.fspath(filepath))
    action[CLIP_FPS_KEY] = float(fps)
    action[SOURCE_FPS_KEY] = float(source_fps)
    if cyclic:
        keys.make_cyclic(action)
    if fps_mode == "SET_SCENE":
        scene.set_scene_fps(sc, fps)
    if update_scene_range:
        sc.frame_end = max(sc.frame_end, frame_start + num_frames - 1)


def load_files(context, paths, *, report=print, **options) -> list:
    """:func:`load` for several files (``options`` as for it); returns ``[(object, action)]``.

    All or nothing: every file is parsed before the scene changes (a malformed one
    raises ``BvhError`` naming it), and if an import fails after others went in, what
    this call made is removed again and the scene comes back as it was (frame rate and
    range, active object, selection, mode).  Anything else that goes wrong with a file
    (a number out of range, too many frames, no memory) is a ValueError naming it.
    """
    paths = [os.fspath(p) for p in paths]
    for path in paths:
        if os.path.exists(path) and not os.path.isfile(path):
            # A folder, a device (/dev/zero never ends) or a pipe (may never return).
            raise ValueError(f"{path}: not a file")
    parsed = [_named_errors(path, bvh.read_channels, path, report=report) for path in paths]
    state = SceneState(context)
    made = []
    try:
        for path, ch in zip(paths, parsed):
            made.append(_named_errors(path, load, context, path, channels=ch, report=report, **options))
    except Exception:
        target = options.get("target")
        state.restore(context, [(None, None, action) if ob == target else (ob, ob.data, action)
                                for ob, action in made])
        raise
    return made


def _named_errors(path, fn, *args, **kwargs):
    """``fn(*args, **kwargs)``; a ValueError that does not name the file, or an
    arithmetic or memory error, becomes a ValueError naming it."""
    name = bpy.path.display_name_from_filepath(path)
    try:
        return fn(*args, **kwargs)
    except ValueError as exc:
        if name in str(exc):
            raise
        raise ValueError(f"{name}: {exc}") from None
    except (ArithmeticError, MemoryError, RecursionError) as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"{name}: cannot import ({type(exc).__name__}: {reason})") from None


class SceneState:
    """What an import may change in the scene, captured so a failed import can put it
    back: frame rate and range, current frame, active object, selection and mode."""

    def __init__(self, context):
        sc = context.scene
        self.frames = (sc.render.fps, sc.render.fps_base, sc.frame_start, sc.frame_end, sc.frame_current)
        view_layer = context.view_layer
        active = view_layer.objects.active
        self.active = active.name if active is not None else None
        self.mode = active.mode if active is not None else "OBJECT"
        self.selected = {o.name for o in view_layer.objects if o.select_get()}

    def restore(self, context, made) -> None:
        """Remove what imports made (``(object, armature, action)``, None where one made
        none), newest first, and put the captured state back."""
        for ob, arm, action in reversed(made):
            if action is not None:
                bpy.data.actions.remove(action)
            if ob is not None:
                bpy.data.objects.remove(ob)
            if arm is not None:
                bpy.data.armatures.remove(arm)
        sc = context.scene
        r = sc.render
        r.fps, r.fps_base, sc.frame_start, sc.frame_end, sc.frame_current = self.frames
        objects = context.view_layer.objects
        for o in objects:
            if o.select_get() != (o.name in self.selected):
                o.select_set(o.name in self.selected)
        active = objects.get(self.active) if self.active is not None else None
        if active is not None:
            objects.active = active
            if active.mode != self.mode:
                bpy.ops.object.mode_set(mode=self.mode)
        elif self.active is None and objects.active is not None:
            objects.active = None


def parse_role_overrides(text: str) -> dict:
    """``"hand_r=RightHand, head=Head"`` -> ``{"hand_r": "RightHand", "head": "Head"}``."""
    out = {}
    for item in filter(None, (x.strip() for x in (text or "").split(","))):
        role, sep, bone = item.partition("=")
        if not sep or not role.strip():
            raise ValueError(f"role override {item!r}: expected role=bone")
        out[role.strip()] = bone.strip() or None
    return out


def retarget_onto(motion, rig, roles, target_roles) -> tuple:
    """``(on_rig, source_map, target_map)``: ``motion`` (Blender space) retargeted onto
    ``rig`` (a :class:`.rig.Rig`) by bone roles, its joints in the rig's order; ``roles``
    and ``target_roles`` are the user's role overrides (or empty).  Raises ValueError
    naming a bad override."""
    from ..painanim import retarget
    from ..painanim import roles as _roles

    try:
        src_map = _roles.detect(motion.skeleton, roles or None)
        dst_map = _roles.detect(rig.skeleton, target_roles or None)
    except KeyError as exc:
        raise ValueError(f"role override: {exc.args[0]}") from None
    on_rig = retarget.retarget(motion, rig.skeleton, source_roles=src_map, target_roles=dst_map,
                               target_up=rig.up, target_unit=rig.unit)
    if on_rig.skeleton.names != rig.skeleton.names:
        on_rig = reorder_joints(on_rig, rig.skeleton.names)
    return on_rig, src_map, dst_map


def _load_onto(context, ob, motion, name, filepath, *, frame_start, action_name, fps_mode, roles,
               target_roles, update_scene_range, cyclic, source_fps, report):
    """:func:`load` onto the armature ``ob``: ``motion`` (Blender space, resampled if
    asked) retargeted onto it and written as a new action, kept by :func:`.nla.keep_action`
    (the active action when ``ob`` plays none, else a fake user); the keys are checked
    before anything is made."""
    from ..painanim import retarget

    if ob.type != "ARMATURE":
        raise ValueError(f"{ob.name!r} is not an armature")
    if control_rig.is_control_rig(ob):  # a generated Rigify rig: key its FK controls
        return control_rig.load_onto(context, ob, motion, name, filepath, frame_start=frame_start,
                                     action_name=action_name, fps_mode=fps_mode, roles=roles,
                                     target_roles=target_roles, update_scene_range=update_scene_range,
                                     cyclic=cyclic, source_fps=source_fps, report=report)
    rig = rig_from_armature(ob)
    on_rig, src_map, dst_map = retarget_onto(motion, rig, roles, target_roles)
    report({"INFO"}, f"Bone roles: {name} matched the {src_map.rig} map, {ob.name} the {dst_map.rig} map")
    unmatched = []
    for w in on_rig.warnings:
        if w.startswith(retarget.UNMATCHED_PREFIX):
            unmatched = w[len(retarget.UNMATCHED_PREFIX):].split(", ")
    # Each bone keyed in the rotation mode it has: nothing about the user's bones changes.
    modes = [ob.pose.bones[n].rotation_mode for n in rig.skeleton.names]
    curves, values, groups = keys.pose_channels(on_rig, rig, rotation_mode=modes)
    check_keys(name, curves, values)
    state = SceneState(context)
    action = None
    try:
        action, slot = keys.write_pose_curves(ob, rig, curves, values, groups, on_rig.num_frames,
                                               action_name=action_name or name, frame_start=frame_start,
                                               assign=False, owned=False, handles=False)
        _finish(context.scene, action, filepath, frame_start, on_rig.num_frames, fps_mode, motion.fps, cyclic,
                update_scene_range, source_fps)
        kept = nla.keep_action(ob, action, slot)
    except Exception:
        state.restore(context, [(None, None, action)])
        raise
    if unmatched:
        level, text = rigmap.unmatched_report(rig.skeleton, dst_map, unmatched, ob.name, name)
        report({level}, text)
    report({"INFO"}, f"Imported {name} onto {ob.name}: {on_rig.num_frames} frames as action {action.name}, {kept}")
    _warn_rate(action, context.scene, report)
    return ob, action
