"""Preview renders of a bake: a Workbench movie and a labelled contact sheet.

Armatures do not render, so a stand-in body is built: one mesh with a box per bone,
skinned 1:1 to its bone (Armature modifier), plus a floor and a camera that follows the
root across the ground (Copy Location constraint, no keyframes).  Everything made here
is removed again by ``cleanup`` so a saved file is not touched.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import bpy

import numpy as np

PROXY_TAG = "painanim_preview"


def _bone_boxes(ob):
    """Vertices, faces and per-vertex bone names of a box around every bone."""
    verts, faces, groups = [], [], []
    lengths = [b.length for b in ob.data.bones if b.length > 1e-6]
    avg = float(np.median(lengths)) if lengths else 0.1
    for b in ob.data.bones:
        head = np.array(b.head_local)
        tail = np.array(b.tail_local)
        m = np.array(b.matrix_local)[:3, :3]
        length = max(b.length, 1e-6)
        if length < 0.2 * avg:
            continue
        r = 0.12 * avg + 0.07 * length
        x, z = m[:, 0] * r, m[:, 2] * r
        base = len(verts)
        for end in (head, tail):
            for sx, sz in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
                verts.append(end + sx * x + sz * z)
        faces += [(base + 0, base + 1, base + 2, base + 3), (base + 7, base + 6, base + 5, base + 4)]
        for k in range(4):
            a, c = base + k, base + (k + 1) % 4
            faces.append((a, c, c + 4, a + 4))
        groups += [b.name] * 8
    return np.array(verts), faces, groups


def build_proxy(context, ob):
    """A skinned box figure, floor, camera and light for ``ob``; returns the new objects."""
    verts, faces, groups = _bone_boxes(ob)
    me = bpy.data.meshes.new(f"{ob.name} preview")
    me.from_pydata([tuple(v) for v in verts], [], faces)
    me.update()
    body = bpy.data.objects.new(f"{ob.name} preview", me)
    body.matrix_world = ob.matrix_world
    body[PROXY_TAG] = 1
    context.scene.collection.objects.link(body)
    for name in dict.fromkeys(groups):
        vg = body.vertex_groups.new(name=name)
        vg.add([i for i, g in enumerate(groups) if g == name], 1.0, "REPLACE")
    mod = body.modifiers.new("Armature", "ARMATURE")
    mod.object = ob
    body.color = (0.85, 0.35, 0.25, 1.0)

    floor_me = bpy.data.meshes.new("preview floor")
    s = 40.0
    floor_me.from_pydata([(-s, -s, 0), (s, -s, 0), (s, s, 0), (-s, s, 0)], [], [(0, 1, 2, 3)])
    floor = bpy.data.objects.new("preview floor", floor_me)
    floor[PROXY_TAG] = 1
    floor.color = (0.75, 0.75, 0.72, 1.0)
    context.scene.collection.objects.link(floor)

    cam_data = bpy.data.cameras.new("preview camera")
    cam_data.lens = 35
    cam = bpy.data.objects.new("preview camera", cam_data)
    cam[PROXY_TAG] = 1
    context.scene.collection.objects.link(cam)
    root = ob.data.bones[0].name
    # Side view: camera 4.6 m to the side at chest height, looking slightly down,
    # following the root on the ground plane only.
    cam.location = (4.6, 0.0, 1.25)
    cam.rotation_euler = (np.radians(85), 0.0, np.radians(90))
    con = cam.constraints.new("COPY_LOCATION")
    con.target = ob
    con.subtarget = root
    con.use_z = False
    con.use_offset = True
    context.scene.camera = cam
    return [body, floor, cam]


def cleanup(objs) -> None:
    for o in objs:
        data = o.data
        bpy.data.objects.remove(o)
        if data is not None and data.users == 0:
            if isinstance(data, bpy.types.Mesh):
                bpy.data.meshes.remove(data)
            elif isinstance(data, bpy.types.Camera):
                bpy.data.cameras.remove(data)
            elif isinstance(data, bpy.types.Curve):
                bpy.data.curves.remove(data)


def _setup_render(scene, width=480, height=270):
    r = scene.render
    r.engine = "BLENDER_WORKBENCH"
    r.resolution_x, r.resolution_y, r.resolution_percentage = width, height, 100
    shading = scene.display.shading
    shading.light = "STUDIO"
    shading.color_type = "OBJECT"
    scene.display.render_aa = "8"


def render_movie(context, ob, path, result=None, *, frame_start=None, frame_end=None) -> Path:
    """Render the scene's frame range (or the bake's) to an H.264 ``path``."""
    scene = context.scene
    path = Path(path).resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    objs = build_proxy(context, ob)
    old = (scene.frame_start, scene.frame_end, scene.render.filepath)
    try:
        _setup_render(scene)
        if result is not None:
            scene.frame_start = ob.painanim.frame_start if hasattr(ob, "painanim") else 1
            scene.frame_end = scene.frame_start + result.motion.num_frames - 1
        if frame_start is not None:
            scene.frame_start = frame_start
        if frame_end is not None:
            scene.frame_end = frame_end
        ims = scene.render.image_settings
        if hasattr(ims, "media_type"):
            ims.media_type = "VIDEO"          # 5.0: must come before FFMPEG
        ims.file_format = "FFMPEG"
        ff = scene.render.ffmpeg
        ff.format, ff.codec, ff.constant_rate_factor = "MPEG4", "H264", "MEDIUM"
        tmp = tempfile.mkdtemp(prefix="painanim_movie_")
        scene.render.filepath = os.path.join(tmp, "movie_")
        bpy.ops.render.render(animation=True)
        made = sorted(Path(tmp).glob("movie_*.mp4"))
        if not made:
            raise RuntimeError("the movie render produced no file")
        os.replace(made[0], path)
    finally:
        scene.frame_start, scene.frame_end, scene.render.filepath = old
        cleanup(objs)
    return path


def contact_sheet(context, ob, path, frames, labels, *, columns=4, width=480, height=270) -> Path:
    """Render ``frames`` and tile them, each with its label, into one PNG at ``path``."""
    scene = context.scene
    path = Path(path).resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    objs = build_proxy(context, ob)
    text_data = bpy.data.curves.new("preview label", "FONT")
    text = bpy.data.objects.new("preview label", text_data)
    text[PROXY_TAG] = 1
    scene.collection.objects.link(text)
    text.color = (0.05, 0.05, 0.05, 1.0)
    text_data.size = 0.22
    cam = scene.camera
    text.parent = cam
    text.location = (-1.40, 0.64, -3.0)
    objs.append(text)
    old = (scene.frame_current, scene.render.filepath)
    tiles = []
    try:
        _setup_render(scene, width, height)
        ims = scene.render.image_settings
        if hasattr(ims, "media_type"):
            ims.media_type = "IMAGE"
        ims.file_format = "PNG"
        ims.color_mode = "RGBA"
        tmp = Path(tempfile.mkdtemp(prefix="painanim_sheet_"))
        for i, (f, label) in enumerate(zip(frames, labels)):
            scene.frame_set(int(f))
            text_data.body = label
            scene.render.filepath = str(tmp / f"tile_{i:03d}.png")
            bpy.ops.render.render(write_still=True)
            img = bpy.data.images.load(scene.render.filepath)
            px = np.empty(img.size[0] * img.size[1] * 4, dtype=np.float32)
            img.pixels.foreach_get(px)
            tiles.append(px.reshape(img.size[1], img.size[0], 4))
            bpy.data.images.remove(img)
        rows = -(-len(tiles) // columns)
        sheet = np.ones((rows * height, columns * width, 4), dtype=np.float32)
        for i, t in enumerate(tiles):
            r, c = divmod(i, columns)
            # Image rows run bottom-up: the first tile goes in the top-left corner.
            y0 = (rows - 1 - r) * height
            sheet[y0:y0 + height, c * width:(c + 1) * width] = t
        out = bpy.data.images.new("contact sheet", columns * width, rows * height, alpha=True)
        out.pixels.foreach_set(sheet.ravel())
        out.filepath_raw = str(path)
        out.file_format = "PNG"
        out.save()
        bpy.data.images.remove(out)
    finally:
        scene.frame_current, scene.render.filepath = old
        cleanup(objs)
    return path
