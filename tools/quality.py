"""`make quality`: every shared walk against the shared reaction clips, measured and drawn.

For each walk in tests/data (CMU 131_01, the Bandai normal, exhausted and tired walks) and
each reaction clip (the boxing take; the LaFAN1 push and fall-and-get-up takes, with the
reaction event found automatically), with the default, left-hand and long-pain
(``pain_decay`` 14 s) settings, in Blender space (Z up, metres), runs ``make_it_hurt`` and
writes to ``out/quality/`` (or ``--out``):

* ``figures.md`` and ``figures.json``: the animator's-eye figures of each run
  (``PainReport.quality``, docs/design.md §8), lengths in cm for a 1.7 m body;
* ``sheets/WALK__REACTION__SETTING.png``: a labelled stick-figure contact sheet, one cell
  every 0.5 s (more when the result is long), each cell a side view (the body's forward to
  the right) and a front view (facing the viewer) in the body's own frame, with the stage
  name, the frame and the time, the floor (the reaction's), the head sphere (red on frames
  where the reaching arm is inside it), the reaching arm in red and the other in blue, and
  planted foot points in green.

No download, no extra dependency: the PNGs come from ``raster.py`` (numpy + zlib).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(HERE))

import raster  # noqa: E402

from painanim import anatomy, bvh, pipeline, space  # noqa: E402
from painanim import quality as Q  # noqa: E402
from painanim.settings import PainSettings  # noqa: E402

DATA = REPO / "tests" / "data"
WALKS = {"cmu": "cmu/cmu_131_01_start_walk_stop.bvh", "bandai_normal": "bandai/bandai_d2_walk_normal.bvh",
         "bandai_exhausted": "bandai/bandai_d2_walk_exhausted.bvh", "bandai_tired": "bandai/bandai_d1_walk_tired.bvh"}
REACTIONS = {"boxing": "assimp/boxing_hit_stagger_fall_getup.bvh", "lafan_push": "lafan1/push1_subject2.bvh",
             "lafan_fall": "lafan1/fallAndGetUp3_subject1.bvh"}
SETTINGS = {"default": {}, "left": {"hand": "left"}, "long": {"pain_decay": 14.0}}

VIEW_W, VIEW_H, LABEL_H, COLS = 150, 190, 22, 6
COLOURS = {"trunk": (20, 20, 20), "reach": (220, 30, 30), "free": (40, 90, 220), "leg": (90, 90, 90)}


def read(rel: str):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return space.to_blender(bvh.read(DATA / rel))


def summary(q, rep) -> dict:
    """One table row's figures (cm and cm/s for a 1.7 m body, degrees, seconds, ratios)."""
    cm = 100.0 / q.unit_scale
    st = {s.stage: s for s in q.stages}

    def worst(key):
        rows = [s for s in q.stages if getattr(s, key) is not None]
        return max(rows, key=lambda s: abs(getattr(s, key))) if rows else None

    fl, sl = worst("floor"), worst("slide")
    lr = st.get("lower_return")
    travel = [s for s in q.stages if s.travel_angle is not None]
    frozen = max(q.frozen, key=lambda g: g.seconds, default=None)
    return {
        "frames": rep.frames, "floor_cm": None if fl is None else round(fl.floor * cm, 1),
        "floor_stage": None if fl is None else fl.stage,
        "slide_cm": None if sl is None else round(sl.slide * cm, 1), "slide_stage": None if sl is None else sl.stage,
        "slide_source_cm": None if sl is None or sl.source_slide is None else round(sl.source_slide * cm, 1),
        "glide_lower_return": None if lr is None else round(lr.glide * cm, 1),
        "glide_lower_return_source": None if lr is None or lr.source_glide is None else round(lr.source_glide * cm, 1),
        "head_clearance_cm": None if q.head_clearance is None else round(q.head_clearance * cm, 1),
        "head_inside_s": round(q.head_inside_seconds, 2), "torso_inside_s": round(q.torso_inside_seconds, 2),
        "frozen": None if frozen is None else f"{frozen.group} {frozen.seconds:.2f}s",
        "release_ratio": None if q.release_ratio is None else round(q.release_ratio, 2),
        "boundary_ratio": round(q.worst_boundary_ratio, 2), "loop_repeats": q.loop_repeats,
        "travel_deg": round(max(s.travel_angle for s in travel), 0) if travel else None,
        "lean_lower_return": None if lr is None else round(lr.lean, 1),
        "walk_lean": None if q.walk_lean is None else round(q.walk_lean, 1),
        "over_limit": list(q.over_limit),
    }


COLUMNS = [("walk", "walk"), ("reaction", "reaction"), ("setting", "set"), ("frames", "frames"),
           ("floor_cm", "floor cm"), ("floor_stage", "at"), ("slide_cm", "slide cm"), ("slide_source_cm", "src"),
           ("slide_stage", "at"), ("glide_lower_return", "glide LR cm/s"), ("glide_lower_return_source", "src"),
           ("head_clearance_cm", "head cm"), ("head_inside_s", "in head s"), ("torso_inside_s", "in torso s"),
           ("frozen", "longest still"), ("release_ratio", "release x"), ("boundary_ratio", "boundary x"),
           ("loop_repeats", "loop rep"), ("travel_deg", "travel deg"), ("lean_lower_return", "lean LR"),
           ("walk_lean", "walk lean"), ("over_limit", "over limit")]


def markdown(rows: list) -> str:
    head = "| " + " | ".join(t for _, t in COLUMNS) + " |\n|" + "---|" * len(COLUMNS) + "\n"
    lines = []
    for r in rows:
        cells = []
        for k, _ in COLUMNS:
            v = r.get(k)
            cells.append(", ".join(v) if isinstance(v, list) else ("-" if v is None else str(v)))
        lines.append("| " + " | ".join(cells) + " |")
    limits = (f"Limits (docs/design.md §8, 1.7 m body): floor within {Q.FLOOR_LIMIT * 100:g} cm of the reaction's, "
              f"slide at most max({Q.SLIDE_LIMIT * 100:g} cm, the source's), glide at most {Q.GLIDE_LIMIT}x the "
              f"source's, no arm sample inside the head, frozen at most {Q.FROZEN_SECONDS} s, release at most "
              f"{Q.RELEASE_LIMIT}x, boundary acceleration at most {Q.BOUNDARY_LIMIT}x, no repeated "
              f"{Q.REPEAT_SECONDS} s loop window, travel within {Q.TRAVEL_LIMIT:g} deg of the facing. "
              "Lean: median forward trunk lean in degrees (pelvis to neck).\n\n")
    return "# make quality\n\n" + limits + head + "\n".join(lines) + "\n"


def _colours(motion, side: str) -> list:
    groups = Q.body_groups(motion)
    col = [COLOURS["trunk"]] * len(motion.skeleton)
    reach = "left_arm" if side == "left" else "right_arm"
    for g, joints in groups.items():
        c = COLOURS["reach"] if g == reach else COLOURS["free"] if g.endswith("arm") else \
            COLOURS["leg"] if g.endswith("leg") else COLOURS["trunk"]
        for j in joints:
            col[j] = c
    return col


def draw_sheet(result, path: Path, title: str, frames=None) -> Path:
    """The contact sheet of one result (module doc); ``frames``: the frames to draw
    (default: one every 0.5 s, or more often on a long result)."""
    m, rep, q = result.motion, result.report, result.report.quality
    u, fps = q.unit_scale, m.fps
    pos, rot = m.forward_kinematics()
    ends = m.end_site_positions((pos, rot))
    fwd = anatomy.facing(m, world=(pos, rot), window=int(round(0.25 * fps)))
    up = m.up_vector
    F = m.num_frames
    if frames is None:
        frames = list(range(0, F, max(int(round(0.5 * fps)), -(-F // 60))))
    rows = -(-len(frames) // COLS)
    cell_w, cell_h = 2 * VIEW_W, VIEW_H + LABEL_H
    top = 40
    cv = raster.Canvas(COLS * cell_w, top + rows * cell_h)
    cv.text(6, 6, title, scale=2)
    cv.text(6, 26, "red: reaching (" + rep.hand + ") arm   blue: free arm   green: planted foot points   "
            "red circle: arm inside the head   over limit: " + (", ".join(q.over_limit) or "none"))
    colours = _colours(m, rep.hand)
    sk = m.skeleton
    clip = Q.Clip(m, (pos, rot))
    stance = Q.stance(clip.feet, m.up_index, fps, u)
    hl = [s for s in result.stages if s[0] == "hand_reach"]
    rel = [s for s in result.stages if s[0] == "hand_release"]
    inside = np.zeros(F, dtype=bool)
    if hl and rel:
        lo, hi = hl[0][1], rel[0][2]
        head_c, _ = Q.clearances(clip, rep.hand, slice(lo, hi + 1), u)
        if head_c is not None:
            inside[lo:hi + 1] = head_c < 0
    head = _head_centres(m, pos, rot, u)
    floor = q.reaction_floor if q.reaction_floor is not None else 0.0
    scale = VIEW_W / (2.2 * u)
    for k, f in enumerate(frames):
        x0, y0 = (k % COLS) * cell_w, top + (k // COLS) * cell_h
        _cell(cv, x0, y0, f, m, result, pos[f], ends[f], fwd[f], up, colours, sk, clip.feet[f], stance[f],
              head[f] if head is not None else None, inside[f], floor, scale, u)
    return cv.save_png(path)


def _head_centres(m, pos, rot, u):
    from painanim import quat, roles

    h = roles.detect(m.skeleton).index("head", m.skeleton)
    if h is None:
        return None
    return pos[:, h] + Q.HEAD_RADIUS * u * quat.rotate(rot[:, h], Q._head_axis(m.skeleton, h))


def _cell(cv, x0, y0, f, m, result, p, e, fwd, up, colours, sk, feet, st, head, inside, floor, scale, u):
    root = p[m.hips_index()]
    left = np.cross(up, fwd)
    cv.rect(x0, y0, x0 + 2 * VIEW_W - 1, y0 + 1, (200, 200, 200))
    cv.rect(x0 + VIEW_W - 1, y0, x0 + VIEW_W, y0 + VIEW_H + LABEL_H, (225, 225, 225))
    for view, axis in enumerate((fwd, left)):
        ox = x0 + view * VIEW_W + VIEW_W / 2
        oy = y0 + VIEW_H - 12

        def px(v, ox=ox, oy=oy, axis=axis):
            d = v - root
            return np.array([ox + (d @ axis) * scale, oy - ((v @ up) - floor) * scale])

        cv.line((x0 + view * VIEW_W + 4, oy), (x0 + (view + 1) * VIEW_W - 6, oy), (170, 170, 170), 1)
        for j in range(len(sk)):
            if sk.parents[j] >= 0:
                cv.line(px(p[sk.parents[j]]), px(p[j]), colours[j], 2)
            if np.isfinite(e[j]).all():
                cv.line(px(p[j]), px(e[j]), colours[j], 2)
        if head is not None:
            c = px(head)
            cv.circle(c[0], c[1], Q.HEAD_RADIUS * u * scale, (230, 0, 0) if inside else (150, 150, 150), 1)
        for k in np.flatnonzero(st):
            c = px(feet[k])
            cv.disc(c[0], c[1], 2.5, (0, 170, 0))
    body = [s for s in result.stages if s[1] <= f <= s[2] and s[0] in pipeline.BODY_STAGES]
    hand = [s for s in result.stages if s[1] <= f <= s[2] and s[0] in pipeline.HAND_STAGES]
    label = (body[0][0] if body else "") + (" / " + hand[0][0].replace("hand_", "") if hand else "")
    cv.text(x0 + 4, y0 + VIEW_H, label)
    cv.text(x0 + 4, y0 + VIEW_H + 10, f"f{f}  {f / m.fps:.1f}s   side | front")


def run(out: Path, walks, reactions, settings, sheets: bool) -> list:
    out.mkdir(parents=True, exist_ok=True)
    if sheets:
        (out / "sheets").mkdir(exist_ok=True)
    rows, data = [], []
    clips = {k: read(WALKS[k]) for k in walks}
    for rk in reactions:
        reaction = read(REACTIONS[rk])
        for wk, walk in clips.items():
            for sk in settings:
                t = time.perf_counter()
                result = pipeline.make_it_hurt(walk, reaction, PainSettings(**SETTINGS[sk]))
                dt = time.perf_counter() - t
                rep = result.report
                row = {"walk": wk, "reaction": rk, "setting": sk, **summary(rep.quality, rep)}
                rows.append(row)
                data.append({**row, "seconds": round(dt, 3), "quality": rep.quality.to_dict(),
                             "stages": [list(s) for s in result.stages]})
                name = f"{wk}__{rk}__{sk}"
                over = ", ".join(rep.quality.over_limit) or "-"
                msg = f"{name}: {rep.frames} frames in {dt:.2f} s, over limit: {over}"
                if sheets:
                    draw_sheet(result, out / "sheets" / f"{name}.png",
                               f"{wk} x {rk} ({sk}) {rep.frames} frames at {rep.fps:g} fps")
                print(msg, flush=True)
    (out / "figures.md").write_text(markdown(rows))
    (out / "figures.json").write_text(json.dumps(data, indent=1))
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(REPO / "out" / "quality"))
    ap.add_argument("--walks", nargs="*", default=list(WALKS), choices=list(WALKS))
    ap.add_argument("--reactions", nargs="*", default=list(REACTIONS), choices=list(REACTIONS))
    ap.add_argument("--settings", nargs="*", default=list(SETTINGS), choices=list(SETTINGS))
    ap.add_argument("--no-sheets", action="store_true", help="the table only")
    a = ap.parse_args(argv)
    rows = run(Path(a.out), a.walks, a.reactions, a.settings, not a.no_sheets)
    print(f"{len(rows)} runs; table in {Path(a.out) / 'figures.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
