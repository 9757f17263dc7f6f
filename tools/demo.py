"""`make demo`: the whole pain pipeline on the shipped sample clips.

Runs the batch command (the same function as ``blender -c painanim bake``) on
``sample_bvh/``: the boxing hit/fall/get-up clip builds the armature, the CMU walk is
retargeted onto it, the timeline is baked to NLA tracks, and it writes
``out/demo.blend`` (with a mannequin on the armature, so the file shows a person),
``out/demo.mp4`` (Workbench, 480x270), ``out/contact_sheet.png`` (frames across the
stages, labelled) and ``out/report.json``.  The renders need EGL on Linux (the batch
command says which package is missing before it bakes).
"""

import argparse
import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import blender_env  # noqa: E402  (before bpy)

SAMPLES = blender_env.REPO / "sample_bvh"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out")
    ap.add_argument("--no-movie", action="store_true", help="skip the movie render")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    blender_env.enable()
    cli = blender_env.sub("operators.cli")
    argv = ["bake", "--walk", str(SAMPLES / "walk_cmu_131_01.bvh"),
            "--reaction", str(SAMPLES / "reaction_boxing_hit_fall_getup.bvh"),
            "--out", str(out / "demo.blend"), "--report", str(out / "report.json"),
            "--contact-sheet", str(out / "contact_sheet.png"), "--mannequin",
            "--overwrite"]           # a second `make demo` replaces the first one's files
    if not args.no_movie:
        argv += ["--preview", str(out / "demo.mp4")]
    code = cli.cli_main(argv)
    if code == 0:
        for name in ("demo.blend", "demo.mp4", "contact_sheet.png", "report.json"):
            p = out / name
            if p.exists():
                print(f"wrote {p} ({p.stat().st_size:,} bytes)")
    blender_env.disable()
    return code


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)
