"""The batch command: ``blender -c painanim bake ...`` (and ``tools/painanim_batch.py``).

    painanim bake --walk W.bvh|DIR --reaction R.bvh [--onto rig.blend [--armature NAME]]
                  [--settings s.json] --out out.blend|DIR [--report r.json] [--preview out.mp4]
                  [--contact-sheet sheet.png] [--jobs N]

Without ``--onto`` a new armature is made from the reaction clip and the walk is
retargeted onto it; with it, both clips are retargeted onto that file's armature (the
only one, or ``--armature``) and the whole file is saved with PainAnim's tracks added.
``--settings`` is JSON with PainSettings fields only (lengths in metres, frames of each
clip at its own rate); unknown keys are rejected by name.  A directory of walks is
baked one output per clip on a pool of worker processes sized to the cores.
Exit codes: 0 success, 1 a bake failed, 2 bad arguments or input (with a one-line
reason on stderr).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path


class CliError(Exception):
    """Bad input: exit code 2 with this one-line message."""


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="painanim", description="PainAnim batch commands")
    sub = ap.add_subparsers(dest="command", required=True)
    b = sub.add_parser("bake", help="bake the pain timeline from a walk and a reaction clip")
    b.add_argument("--walk", required=True, help="walk BVH file, or a directory of them")
    b.add_argument("--reaction", required=True, help="impact/recovery BVH file")
    b.add_argument("--onto", help="a .blend whose armature receives the clips and the bake")
    b.add_argument("--armature", help="name of the armature in --onto (needed if it has several)")
    b.add_argument("--settings", help="JSON file of PainSettings fields")
    b.add_argument("--out", required=True, help="output .blend (a directory when --walk is a directory)")
    b.add_argument("--report", help="write the bake's quality report as JSON here")
    b.add_argument("--preview", help="render a Workbench preview movie (.mp4) here")
    b.add_argument("--contact-sheet", dest="contact_sheet",
                   help="render a labelled PNG of frames across the stages here")
    b.add_argument("--fps", type=int, default=30, help="scene frame rate for a new scene (default 30)")
    b.add_argument("--jobs", type=int, default=0, help="worker processes for a directory (default: cores)")
    return ap


def load_settings(path):
    """PainSettings from a JSON file (data only, no code); CliError with the reason."""
    from ..painanim.settings import PainSettings

    if path is None:
        return None
    try:
        with open(path, encoding="utf-8") as fh:
            data = json.load(fh)
    except OSError as exc:
        raise CliError(f"cannot read settings {path}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise CliError(f"settings {path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    try:
        return PainSettings.from_dict(data)
    except (TypeError, ValueError) as exc:
        raise CliError(f"settings {path}: {exc}") from None


def _check_inputs(args):
    if not Path(args.reaction).is_file():
        raise CliError(f"--reaction: no such file {args.reaction}")
    if not Path(args.walk).exists():
        raise CliError(f"--walk: no such file or directory {args.walk}")
    if args.onto and not Path(args.onto).is_file():
        raise CliError(f"--onto: no such file {args.onto}")
    if args.armature and not args.onto:
        raise CliError("--armature needs --onto")
    if args.preview and not args.preview.lower().endswith(".mp4"):
        raise CliError("--preview must name an .mp4 file")
    if args.contact_sheet and not args.contact_sheet.lower().endswith(".png"):
        raise CliError("--contact-sheet must name a .png file")


def bake_one(args, settings, *, report=None) -> dict:
    """One walk + reaction -> one saved .blend (in this process).  Returns the report."""
    import bpy

    from ..painanim.bvh import BvhError
    from . import bake, bvh_import, preview, scene

    report = report or _print_report
    if args.onto:
        try:
            bpy.ops.wm.open_mainfile(filepath=str(Path(args.onto).resolve()), load_ui=False)
        except RuntimeError as exc:
            raise CliError(f"--onto: cannot open {args.onto}: {str(exc).splitlines()[0]}") from None
        arms = [o for o in bpy.data.objects if o.type == "ARMATURE"]
        if args.armature:
            arms = [o for o in arms if o.name == args.armature]
            if not arms:
                raise CliError(f"--armature: no armature named {args.armature!r} in {args.onto}")
        elif len(arms) != 1:
            raise CliError(f"--onto: {args.onto} has {len(arms)} armatures; name one with --armature")
        ob = arms[0]
        ctx = bpy.context
        if ctx.view_layer.objects.get(ob.name) is None:
            raise CliError(f"--armature: {ob.name!r} is not in the active view layer")
        ctx.view_layer.objects.active = ob
    else:
        bpy.ops.wm.read_homefile(use_empty=True)
        sc = bpy.context.scene
        scene.set_scene_fps(sc, args.fps)
        ob = None
    ctx = bpy.context
    try:
        if ob is None:
            ob, reaction = bvh_import.load(ctx, args.reaction, fps_mode="RESAMPLE", rotation_mode="QUATERNION",
                                           action_name="Reaction", report=report)
            ob.name = "PainAnim"
        else:
            _, reaction = bvh_import.load(ctx, args.reaction, fps_mode="RESAMPLE", target=ob,
                                          action_name="Reaction", report=report)
        _, walk = bvh_import.load(ctx, args.walk, fps_mode="RESAMPLE", target=ob, action_name="Walk",
                                  report=report)
    except (BvhError, OSError) as exc:
        raise CliError(str(exc)) from None
    for act in (walk, reaction):
        act.use_fake_user = True
    if hasattr(ob, "painanim"):
        ob.painanim.walk_action = walk
        ob.painanim.reaction_action = reaction
    s = settings
    if s is not None:
        from ..painanim.settings import PainSettings

        s = PainSettings.from_dict(dict(s.to_dict(), fps=scene.scene_fps(ctx.scene)))
    try:
        result = bake.bake_pain(ctx, ob, walk, reaction, s, report=report)
    except bake.BakeError as exc:
        raise CliError(f"bake failed: {exc}") from None
    out = Path(args.out).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    bpy.ops.wm.save_as_mainfile(filepath=str(out), check_existing=False)
    rep = bake.report_json(result)
    rep["output"] = str(out)
    if args.report:
        Path(args.report).parent.mkdir(parents=True, exist_ok=True)
        Path(args.report).write_text(json.dumps(rep, indent=1))
    if args.preview:
        preview.render_movie(ctx, ob, args.preview, result)
    if args.contact_sheet:
        frames, labels = sheet_frames(result, frame_start=1)
        preview.contact_sheet(ctx, ob, args.contact_sheet, frames, labels)
    return rep


def sheet_frames(result, frame_start=1, per_stage=2):
    """Scene frames and labels across the body stages (``per_stage`` each)."""
    from ..painanim import pipeline

    frames, labels = [], []
    fps = result.report.fps
    for name, first, last in result.stages:
        if name not in pipeline.BODY_STAGES or last < first:
            continue
        for k in range(per_stage):
            f = first + (last - first) * (k + 1) // (per_stage + 1)
            frames.append(frame_start + f)
            labels.append(f"{name.replace('_', ' ')}  {f / fps:.1f} s")
    return frames, labels


def _print_report(kind, msg):
    level = next(iter(kind)) if kind else "INFO"
    stream = sys.stderr if level in ("ERROR", "WARNING") else sys.stdout
    print(f"{level.title()}: {msg}", file=stream)


def _worker_command(args, walk: Path, out: Path, report: Path = None) -> list:
    """The command that bakes one walk in a fresh process (same binary, same command)."""
    import bpy

    rest = ["bake", "--walk", str(walk), "--reaction", args.reaction, "--out", str(out), "--fps", str(args.fps)]
    for opt in ("onto", "armature", "settings"):
        v = getattr(args, opt)
        if v:
            rest += [f"--{opt}", v]
    if report:
        rest += ["--report", str(report)]
    if bpy.app.binary_path:
        return [bpy.app.binary_path, "-b", "--python-exit-code", "1", "-c", "painanim"] + rest
    batch = Path(__file__).resolve().parents[1] / "tools" / "painanim_batch.py"
    return [sys.executable, str(batch)] + rest


def bake_directory(args, settings) -> int:
    walks = sorted(p for p in Path(args.walk).iterdir() if p.suffix.lower() == ".bvh")
    if not walks:
        raise CliError(f"--walk: no .bvh files in {args.walk}")
    if args.preview or args.contact_sheet:
        raise CliError("--preview and --contact-sheet work with one walk file, not a directory")
    out_dir = Path(args.out)
    if out_dir.suffix.lower() == ".blend":
        raise CliError("--out must be a directory when --walk is a directory")
    out_dir.mkdir(parents=True, exist_ok=True)
    jobs = args.jobs or os.cpu_count() or 1
    reports = {}

    def run(walk):
        out = out_dir / (walk.stem + ".blend")
        rep = out_dir / (walk.stem + ".json")
        proc = subprocess.run(_worker_command(args, walk, out, rep), capture_output=True, text=True)
        tail = (proc.stderr.strip().splitlines() or [""])[-1]
        return walk, proc.returncode, rep, tail

    failed = 0
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        for walk, code, rep, tail in pool.map(run, walks):
            if code == 0 and rep.exists():
                reports[walk.name] = json.loads(rep.read_text())
                print(f"Info: {walk.name}: baked -> {out_dir / (walk.stem + '.blend')}")
            else:
                failed += 1
                reports[walk.name] = {"error": tail}
                print(f"Error: {walk.name}: {tail}", file=sys.stderr)
    if args.report:
        Path(args.report).write_text(json.dumps(reports, indent=1))
    print(f"Info: baked {len(walks) - failed} of {len(walks)} walks on {jobs} processes")
    return 1 if failed else 0


def cli_main(argv) -> int:
    """Entry point for ``blender -c painanim`` (and the bpy-module script)."""
    ap = _parser()
    try:
        args = ap.parse_args(list(argv))
    except SystemExit as exc:
        return int(exc.code or 0)
    try:
        _check_inputs(args)
        settings = load_settings(args.settings)
        if args.command == "bake":
            if Path(args.walk).is_dir():
                return bake_directory(args, settings)
            bake_one(args, settings)
            return 0
    except CliError as exc:
        print(f"painanim: error: {exc}", file=sys.stderr)
        return 2
    return 2
