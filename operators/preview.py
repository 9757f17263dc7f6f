"""Preview renders of a bake: a Workbench movie and a labelled contact sheet.

Armatures do not render, so the rig gets its mannequin (:mod:`.mannequin`: capsules on
the bones, head and hands in their own colours; one the user added is used as it is),
plus a floor and a camera that follows the root across the ground (Copy Location
constraint, no keyframes).  Everything made here is removed again by ``cleanup`` so a
saved file is not touched.
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

import bpy

import numpy as np

from . import mannequin

PROXY_TAG = "painanim_preview"

# Headless rendering on Linux: Blender (and the bpy module) draws Workbench and EEVEE
# through EGL, loading libEGL.so.1 (the GLVND loader) at the first render, which loads a
# vendor driver named by a JSON file in GLVND's vendor folders.  Either missing aborts
# the process ("Couldn't open libEGL.so.1"; "Couldn't find current GLX or EGL context").
EGL_LIBRARY = "libEGL.so.1"
EGL_VENDOR_DIRS = ("/etc/glvnd/egl_vendor.d", "/usr/share/glvnd/egl_vendor.d")
EGL_LOADER_PACKAGE = "install the EGL loader (Debian/Ubuntu: apt install libegl1; Fedora: dnf install libglvnd-egl)"
EGL_DRIVER_PACKAGE = "install an EGL driver (Debian/Ubuntu: apt install libegl-mesa0; Fedora: dnf install mesa-libEGL)"


def _egl_vendor_files() -> list:
    """The vendor JSON files GLVND would read (its ``__EGL_VENDOR_LIBRARY_FILENAMES`` /
    ``__EGL_VENDOR_LIBRARY_DIRS`` settings, else its default folders); None when none
    of those folders exists (an EGL that is not GLVND: nothing to check)."""
    names = os.environ.get("__EGL_VENDOR_LIBRARY_FILENAMES")
    if names:
        return [Path(n) for n in names.split(":") if n]
    dirs = os.environ.get("__EGL_VENDOR_LIBRARY_DIRS")
    folders = [Path(d) for d in (dirs.split(":") if dirs else EGL_VENDOR_DIRS) if d]
    if not any(f.is_dir() for f in folders):
        return None
    return sorted(p for f in folders if f.is_dir() for p in f.glob("*.json"))


def _loads(library: str) -> bool:
    import ctypes

    try:
        ctypes.CDLL(library)
    except OSError:
        return False
    return True


def headless_render_problem(library: str = EGL_LIBRARY):
    """Why a render would abort this process, as one line naming the package to install,
    or None when it can render: in background mode on Linux, ``library`` (the EGL
    loader) must load and GLVND must find an EGL driver whose library loads.  Nothing
    is initialised (the libraries are only loaded, as the first render would)."""
    if not sys.platform.startswith("linux") or not bpy.app.background:
        return None
    if not _loads(library):
        return f"rendering without a display needs EGL, and {library} cannot be loaded: {EGL_LOADER_PACKAGE}"
    files = _egl_vendor_files()
    if files is None:
        return None
    for f in files:
        try:
            lib = json.loads(f.read_text())["ICD"]["library_path"]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        if isinstance(lib, str) and _loads(lib):
            return None
    where = f"none of {', '.join(str(f) for f in files)} names a library that loads" if files else "no vendor file"
    return f"rendering without a display needs an EGL driver, and GLVND finds none ({where}): {EGL_DRIVER_PACKAGE}"


def _flat_material(name, colour):
    mat = bpy.data.materials.new(name)
    mat.diffuse_color = colour
    mat[PROXY_TAG] = 1
    return mat


def build_proxy(context, ob):
    """The mannequin (:mod:`.mannequin`; the one already there is kept), a floor, a
    camera and a light for ``ob``; returns the objects made here (for :func:`cleanup`)."""
    made = []
    if mannequin.find(ob) is None:
        body = mannequin.build(context, ob, collection=context.scene.collection)
        body[PROXY_TAG] = 1
        made.append(body)

    floor_me = bpy.data.meshes.new("preview floor")
    s = 40.0
    floor_me.from_pydata([(-s, -s, 0), (s, -s, 0), (s, s, 0), (-s, s, 0)], [], [(0, 1, 2, 3)])
    floor = bpy.data.objects.new("preview floor", floor_me)
    floor[PROXY_TAG] = 1
    floor.color = (0.75, 0.75, 0.72, 1.0)
    floor_me.materials.append(_flat_material("preview floor", floor.color))
    context.scene.collection.objects.link(floor)

    cam_data = bpy.data.cameras.new("preview camera")
    cam_data.lens = 35
    cam = bpy.data.objects.new("preview camera", cam_data)
    cam[PROXY_TAG] = 1
    context.scene.collection.objects.link(cam)
    root = ob.data.bones[0].name
    # Side view: camera 3.9 m to the side at waist height, looking slightly down,
    # following the root on the ground plane only (a figure lying down still fits).
    cam.location = (3.9, 0.0, 1.0)
    cam.rotation_euler = (np.radians(88), 0.0, np.radians(90))
    con = cam.constraints.new("COPY_LOCATION")
    con.target = ob
    con.subtarget = root
    con.use_z = False
    con.use_offset = True
    context.scene.camera = cam
    return made + [floor, cam]


def cleanup(objs) -> None:
    """Delete ``objs``, then their data and materials if nothing else uses them."""
    removers = {bpy.types.Mesh: bpy.data.meshes, bpy.types.Camera: bpy.data.cameras,
                bpy.types.Curve: bpy.data.curves}
    for o in objs:
        data = o.data
        mats = [m for m in getattr(data, "materials", ()) if m is not None]
        bpy.data.objects.remove(o)
        if data is not None and data.users == 0:
            store = next((v for k, v in removers.items() if isinstance(data, k)), None)
            if store is not None:
                store.remove(data)
        for m in mats:
            if m.users == 0:
                bpy.data.materials.remove(m)


def _setup_render(scene, width=480, height=270):
    r = scene.render
    r.engine = "BLENDER_WORKBENCH"
    r.resolution_x, r.resolution_y, r.resolution_percentage = width, height, 100
    shading = scene.display.shading
    shading.light = "STUDIO"
    shading.color_type = "MATERIAL"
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
    text_data.materials.append(_flat_material("preview label", text.color))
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
