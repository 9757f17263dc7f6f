"""The batch command: ``blender -c painanim bake ...`` (and ``tools/painanim_batch.py``).

    painanim bake --walk W.bvh|DIR --reaction R.bvh [--onto rig.blend [--armature NAME]]
                  [--settings s.json] --out out.blend|DIR [--report r.json] [--preview out.mp4]
                  [--contact-sheet sheet.png] [--mannequin] [--fps N] [--jobs N] [--overwrite]
                  [--event N|auto] [--reaction-range A:B] [--loop-range A:B] [--walk-range A:B]
                  [--idle IDLE.bvh [--idle-range A:B]]

Without ``--onto`` a new armature is made from the reaction clip and the walk is
retargeted onto it; with it, both clips are retargeted onto that file's armature (the
only one, or ``--armature``) and the whole file is saved with PainAnim's tracks added.
``--settings`` is JSON with PainSettings fields only (lengths in metres; ranges in frames
of each clip as imported, at the scene's rate: ``--fps``, or the ``--onto`` file's; or in
seconds from the clip's first frame with ``"range_unit": "seconds"``); unknown keys are
rejected by name.  ``--reaction-range``, ``--loop-range`` and ``--walk-range`` set those
ranges, in frames (``595:800``) or in seconds (``19.8s:26.7s``, the same whatever the
file's and the scene's rates).  ``--idle`` imports a standing or hurting idle clip onto
the armature (retargeted as the walk is) and makes the hurt loop from it instead of the
reaction's still stretch; ``--idle-range`` picks its frames.  A directory of walks is baked one output per clip
(``NAME.blend`` and its report ``NAME.json``) on a pool of
worker processes, ``--jobs`` of them (1 to the number of cores; 0, the default: all).

Inputs are checked before anything is baked (docs/design.md §11): the settings file is
read whole up to 1 MiB, must be UTF-8 JSON nested at most 16 deep with integers of at
most 18 digits and finite numbers (no NaN or Infinity); ``--fps`` is 1..240; every
output must be a new file in a writable folder, never one of the inputs (the same file
by any path, case-insensitively where the file system is), never two outputs the same
(folder jobs whose outputs differ only by case are refused), and an existing file is
replaced only with ``--overwrite``.  Each output is written under a temporary name in
its own folder and renamed into place only when all of that bake's outputs are done.
``--preview`` and ``--contact-sheet`` render the rig's mannequin with Workbench, which
without a display (Linux) goes through EGL: a missing EGL loader or driver is refused
first, naming the package, instead of aborting the process after the bake.
``--mannequin`` saves the mannequin in the .blend too.

Exit codes: 0 success, 1 a bake failed, 2 bad arguments or input; either failure
prints one line on stderr (``painanim: error: ...``), never a traceback (set
``PAINANIM_DEBUG=1`` to see one for an unexpected error).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import secrets
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

FPS_RANGE = (1, 240)                 # --fps: scene frames per second
SETTINGS_MAX_BYTES = 1 << 20         # a settings file is a few hundred bytes
SETTINGS_MAX_DEPTH = 16              # objects and lists nested in the settings file
SETTINGS_MAX_DIGITS = 18             # digits of an integer in the settings file


class CliError(Exception):
    """Bad input: exit code 2 with this one-line message."""


class BakeFailed(Exception):
    """A bake or a write failed after the input was accepted: exit code 1, one line."""


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are a :class:`CliError` (one line, exit 2), not usage text."""

    def error(self, message):
        raise CliError(message)


def _parser() -> argparse.ArgumentParser:
    ap = _Parser(prog="painanim", description="PainAnim batch commands")
    sub = ap.add_subparsers(dest="command", required=True)
    b = sub.add_parser("bake", help="bake the pain timeline from a walk and a reaction clip")
    b.add_argument("--walk", required=True, help="walk BVH file, or a directory of them")
    b.add_argument("--reaction", required=True, help="impact/recovery BVH file")
    b.add_argument("--idle", help="a standing or hurting idle BVH file the hurt loop is made from (default: the "
                                  "reaction's still stretch)")
    b.add_argument("--onto", help="a .blend whose armature receives the clips and the bake")
    b.add_argument("--armature", help="name of the armature in --onto (needed if it has several)")
    b.add_argument("--settings", help="JSON file of PainSettings fields")
    b.add_argument("--out", required=True, help="output .blend (a directory when --walk is a directory)")
    b.add_argument("--report", help="write the bake's quality report as JSON (.json) here")
    b.add_argument("--preview", help="render a Workbench preview movie (.mp4) here")
    b.add_argument("--contact-sheet", dest="contact_sheet",
                   help="render a labelled PNG of frames across the stages here")
    b.add_argument("--mannequin", action="store_true",
                   help="add a mannequin (a simple body on the bones, as Add Mannequin) to the saved .blend")
    b.add_argument("--fps", type=int, default=30,
                   help=f"scene frame rate for a new scene, {FPS_RANGE[0]}..{FPS_RANGE[1]} (default 30)")
    b.add_argument("--jobs", type=int, default=0,
                   help="worker processes for a directory, 1..cores (default 0: all cores)")
    b.add_argument("--overwrite", action="store_true", help="replace output files that already exist")
    for which, eg in (("reaction", "595:800 or 19.8s:26.7s"), ("loop", "736:799 or 24.5s:26.6s"),
                      ("walk", "60:249 or 2s:8.3s"), ("idle", "805:993 or 6.7s:8.3s")):
        b.add_argument(f"--{which}-range", dest=f"{which}_range", metavar="FIRST:LAST",
                       help=f"the {which} range, in frames of the clip as imported (at the scene's rate) or in "
                            f"seconds from its first frame (e.g. {eg}); overrides the settings file")
    b.add_argument("--event", default="auto",
                   help="which of the reaction clip's hits, pushes and falls to react to, counted from 0 "
                        "(default: auto, the first whose recovery is in the clip; --report lists them)")
    return ap


def _one_line(exc) -> str:
    """An exception's message as one line (its first), or its type's name."""
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    return lines[0] if lines else type(exc).__name__


# ------------------------------------------------------------------------------------
# The settings file
# ------------------------------------------------------------------------------------

class _JsonRefused(Exception):
    """A JSON number the settings file may not hold (raised inside the decoder's hooks)."""


def _json_int(text: str) -> int:
    digits = len(text.lstrip("-"))
    if digits > SETTINGS_MAX_DIGITS:
        raise _JsonRefused(f"an integer of {digits} digits ({text[:12]}...); at most {SETTINGS_MAX_DIGITS}")
    return int(text)


def _json_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _JsonRefused(f"the number {text[:24]} is beyond the range of a float")
    return value


def _json_constant(name: str):
    raise _JsonRefused(f"{name} is not a number JSON allows")


_JSON_TOKEN = re.compile(r'\\.|["\[\]{}]', re.S)


def json_depth(text: str) -> int:
    """How deep objects and lists nest in JSON ``text`` (brackets inside strings do not
    count); linear in the text, no recursion, so any input is safe to measure."""
    depth = deepest = 0
    in_string = False
    for m in _JSON_TOKEN.finditer(text):
        tok = m.group()
        if tok == '"':
            in_string = not in_string
        elif in_string or len(tok) == 2:
            continue
        elif tok in "[{":
            depth += 1
            deepest = max(deepest, depth)
        else:
            depth -= 1
    return deepest


def read_settings_json(path) -> dict:
    """The JSON object in settings file ``path``; CliError with the reason for a file that
    cannot be read, is over 1 MiB, is not UTF-8, nests deeper than 16, holds an integer
    over 18 digits, a non-finite number, or is not a JSON object."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read(SETTINGS_MAX_BYTES + 1)
    except OSError as exc:
        raise CliError(f"cannot read settings {path}: {exc.strerror or _one_line(exc)}") from None
    if len(raw) > SETTINGS_MAX_BYTES:
        raise CliError(f"settings {path}: larger than {SETTINGS_MAX_BYTES // (1 << 20)} MiB; "
                       f"a settings file is a small JSON object")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise CliError(f"settings {path}: not UTF-8 text (byte {exc.start + 1} is 0x{raw[exc.start]:02x})") from None
    depth = json_depth(text)
    if depth > SETTINGS_MAX_DEPTH:
        raise CliError(f"settings {path}: nested {depth} deep; at most {SETTINGS_MAX_DEPTH} levels")
    try:
        data = json.loads(text, parse_int=_json_int, parse_float=_json_float, parse_constant=_json_constant)
    except json.JSONDecodeError as exc:
        raise CliError(f"settings {path}: not valid JSON (line {exc.lineno}: {exc.msg})") from None
    except _JsonRefused as exc:
        raise CliError(f"settings {path}: {exc}") from None
    except (RecursionError, ValueError) as exc:
        raise CliError(f"settings {path}: not valid JSON ({_one_line(exc)})") from None
    if not isinstance(data, dict):
        raise CliError(f"settings {path}: must be a JSON object of settings, not a {type(data).__name__}")
    return data


def load_settings(path):
    """PainSettings from a JSON file (data only, no code); CliError with the reason."""
    from ..painanim.settings import PainSettings

    if path is None:
        return None
    data = read_settings_json(path)
    try:
        return PainSettings.from_dict(data)
    except (TypeError, ValueError, OverflowError, KeyError) as exc:
        raise CliError(f"settings {path}: {_one_line(exc)}") from None


def with_event(settings, event: str):
    """``settings`` (None: the defaults) with ``--event`` applied ("auto" changes nothing)."""
    if event == "auto":
        return settings
    from ..painanim.settings import PainSettings

    base = (settings or PainSettings()).to_dict()
    try:
        return PainSettings.from_dict(dict(base, reaction_event=int(event)))
    except ValueError as exc:
        raise CliError(f"--event: {_one_line(exc)}") from None


RANGE_FLAGS = (("--reaction-range", "reaction_range"), ("--loop-range", "loop_range"), ("--walk-range", "walk_range"),
               ("--idle-range", "idle_range"))
_NUMBER = r"(\d{1,12}(?:\.\d{0,12})?|\.\d{1,12})"
_RANGE = re.compile(rf"{_NUMBER}(s?):{_NUMBER}(s?)")


def parse_range(flag: str, text: str) -> tuple:
    """``((first, last), unit)`` of a ``FIRST:LAST`` option: whole frames (``595:800``)
    or seconds, each end written with ``s`` (``19.8s:26.7s``); CliError naming ``flag``
    otherwise.  The numbers are checked against the clip when it is read."""
    m = _RANGE.fullmatch(text.strip().lower())
    if m is None:
        raise CliError(f"{flag}: {text[:40]!r} is not FIRST:LAST in frames (595:800) or seconds (19.8s:26.7s)")
    a, unit_a, b, unit_b = m.groups()
    if unit_a != unit_b:
        raise CliError(f"{flag}: {text!r} mixes frames and seconds; write both ends in one (19.8s:26.7s)")
    if unit_a:
        return (float(a), float(b)), "seconds"
    if "." in a + b:
        raise CliError(f"{flag}: {text!r}: frames are whole numbers (seconds end with s: 19.8s:26.7s)")
    return (int(a), int(b)), "frames"


def with_ranges(settings, args):
    """``settings`` (None: the defaults) with the ``--*-range`` options applied; all the
    ranges, given and from the settings file, must be in one unit (``range_unit``).
    CliError naming the option."""
    given = {name: (flag,) + parse_range(flag, getattr(args, name)) for flag, name in RANGE_FLAGS
             if getattr(args, name, None) is not None}
    if not given:
        return settings
    from ..painanim.settings import PainSettings

    base = (settings or PainSettings()).to_dict()
    units = {unit for _, _, unit in given.values()}
    if len(units) > 1:
        raise CliError(f"{' and '.join(f for f, _, _ in given.values())}: give every range in frames or every "
                       f"range in seconds")
    unit = units.pop()
    kept = [name for _, name in RANGE_FLAGS if name not in given and base[name]]
    if kept and base["range_unit"] != unit:
        raise CliError(f"{next(iter(given.values()))[0]} is in {unit} but the settings file's {kept[0]} is in "
                       f"{base['range_unit']}; give every range in one unit")
    base.update({name: list(value) for name, (_, value, _) in given.items()}, range_unit=unit)
    try:
        return PainSettings.from_dict(base)
    except ValueError as exc:
        flag = next((f for f, name in RANGE_FLAGS if f"'{name}'" in str(exc)), "--*-range")
        raise CliError(f"{flag}: {_one_line(exc)}") from None


# ------------------------------------------------------------------------------------
# Options, inputs and outputs
# ------------------------------------------------------------------------------------

def _cores() -> int:
    return max(1, os.cpu_count() or 1)


def _check_inputs(args):
    if not Path(args.reaction).is_file():
        raise CliError(f"--reaction: no such file {args.reaction}")
    if not Path(args.walk).exists():
        raise CliError(f"--walk: no such file or directory {args.walk}")
    if not (Path(args.walk).is_file() or Path(args.walk).is_dir()):
        raise CliError(f"--walk: {args.walk} is neither a file nor a folder")
    if args.idle is not None and not Path(args.idle).is_file():
        raise CliError(f"--idle: no such file {args.idle}")
    if args.idle_range is not None and args.idle is None:
        raise CliError("--idle-range needs --idle")
    if args.settings and Path(args.settings).exists() and not Path(args.settings).is_file():
        raise CliError(f"--settings: {args.settings} is not a file")
    if args.onto and not Path(args.onto).is_file():
        raise CliError(f"--onto: no such file {args.onto}")
    if args.armature and not args.onto:
        raise CliError("--armature needs --onto")
    lo, hi = FPS_RANGE
    if not lo <= args.fps <= hi:
        raise CliError(f"--fps: {args.fps} is outside {lo}..{hi} frames per second")
    from ..painanim.settings import MAX_EVENT

    if args.event != "auto" and not (args.event.isascii() and args.event.isdigit() and int(args.event) <= MAX_EVENT):
        raise CliError(f"--event: {args.event!r} is neither 'auto' nor an event number 0..{MAX_EVENT}")
    if not 0 <= args.jobs <= _cores():
        raise CliError(f"--jobs: {args.jobs} is outside 1..{_cores()} (the cores here; 0: all of them)")


def _check_renderer(args) -> None:
    """CliError, before anything is read or baked, when ``--preview`` or
    ``--contact-sheet`` is asked for and rendering would abort the process (no EGL
    here: :func:`.preview.headless_render_problem` names the package to install)."""
    flags = [f for f, name in (("--preview", "preview"), ("--contact-sheet", "contact_sheet")) if getattr(args, name)]
    if not flags:
        return
    from . import preview

    problem = preview.headless_render_problem()
    if problem:
        raise CliError(f"{' and '.join(flags)}: {problem}")


def _inputs(args, walks) -> list:
    """``[(flag, path)]`` of every file the command reads."""
    out = [("--walk", w) for w in walks] + [("--reaction", args.reaction)]
    out += [(flag, getattr(args, name)) for flag, name in (("--idle", "idle"), ("--settings", "settings"),
                                                           ("--onto", "onto")) if getattr(args, name)]
    return out


def _path_key(path) -> str:
    return os.path.normcase(os.path.realpath(path))


def _file_id(path):
    """``(device, inode)`` of an existing file (the same for every route to it: links,
    or letter case on a file system that ignores it), else None."""
    try:
        st = os.stat(path)
    except (OSError, ValueError):
        return None
    return st.st_dev, st.st_ino


_NAME_MAX = 255   # bytes in one file or folder name (Linux, macOS, Windows)


def _check_writable(flag, path) -> None:
    """CliError unless ``path`` can be made: not a folder, and its nearest existing
    ancestor is a writable folder (missing folders are made when writing), and no name
    on the way is longer than the file systems allow."""
    p = Path(path)
    longest = max(len(os.fsencode(part)) for part in p.absolute().parts)
    if longest > _NAME_MAX:
        raise CliError(f"{flag}: cannot write {path}: a name of {longest} bytes (at most {_NAME_MAX})")
    if p.is_dir():
        raise CliError(f"{flag}: {path} is a folder; name a file")
    for up in p.absolute().parents:
        if up.exists():
            if not up.is_dir():
                raise CliError(f"{flag}: cannot write {path}: {up} is a file, not a folder")
            if not os.access(up, os.W_OK | os.X_OK):
                raise CliError(f"{flag}: cannot write {path}: folder {up} is not writable")
            return


def check_outputs(outputs, inputs, *, overwrite=False) -> None:
    """Refuse, before anything is baked, outputs (``[(flag, path)]``) that are one of the
    ``inputs`` (``[(flag, path)]``), an option's output without its suffix (``--out``
    .blend, ``--report`` .json, ...), two outputs that are one file (letter case ignored),
    an output that cannot be written, or an existing file without ``overwrite``.
    Raises CliError naming the options; does not touch the file system."""
    by_key = {_path_key(p): (f, p) for f, p in inputs}
    by_id = {_file_id(p): (f, p) for f, p in inputs}
    by_id.pop(None, None)
    for flag, path in outputs:
        hit = by_key.get(_path_key(path)) or by_id.get(_file_id(path))
        if hit is not None:
            raise CliError(f"{flag} {path} is the same file as {hit[0]} {hit[1]}; "
                           f"an output never replaces an input")
    for flag, path in outputs:
        suffix = _SUFFIXES.get(flag)
        if suffix and not path.lower().endswith(suffix):
            raise CliError(f"{flag} must name a {suffix} file, not {path}")
    seen = {}
    for flag, path in outputs:
        key = os.path.realpath(path).casefold()
        if key in seen:
            raise CliError(f"{seen[key][0]} {seen[key][1]} and {flag} {path} are the same output file")
        seen[key] = (flag, path)
    for flag, path in outputs:
        _check_writable(flag, path)
        if Path(path).exists() and not overwrite:
            raise CliError(f"{flag}: {path} exists; give --overwrite to replace it")


_SUFFIXES = {"--out": ".blend", "--report": ".json", "--preview": ".mp4", "--contact-sheet": ".png"}


def _single_outputs(args) -> list:
    return [(flag, getattr(args, name)) for flag, name in (("--out", "out"), ("--report", "report"),
                                                          ("--preview", "preview"),
                                                          ("--contact-sheet", "contact_sheet"))
            if getattr(args, name)]


class Staged:
    """Outputs written under temporary names beside their final ones (same folder, so a
    rename moves them into place), renamed together by :meth:`commit` or removed by
    :meth:`discard`."""

    def __init__(self):
        self.items = []

    def path(self, final) -> Path:
        """A temporary path for ``final`` (its folder made if missing)."""
        final = Path(final).absolute()
        final.parent.mkdir(parents=True, exist_ok=True)
        tmp = final.with_name(f".painanim-{os.getpid()}-{secrets.token_hex(4)}.part{final.suffix}")
        self.items.append((tmp, final))
        return tmp

    def commit(self) -> None:
        for tmp, final in self.items:
            if not tmp.is_file():
                raise BakeFailed(f"{final} was not written")
        for tmp, final in self.items:
            os.replace(tmp, final)
        self.items = []

    def discard(self) -> None:
        for tmp, _final in self.items:
            try:
                tmp.unlink()
            except OSError:
                pass
        self.items = []


# ------------------------------------------------------------------------------------
# One bake
# ------------------------------------------------------------------------------------

# A .blend starts "BLENDER", or is gzip- or zstd-compressed.
_BLEND_MAGIC = (b"BLENDER", b"\x1f\x8b", b"\x28\xb5\x2f\xfd")


def _open_onto(args):
    """Open ``--onto`` and make its armature active; returns the armature object."""
    import bpy

    try:
        with open(args.onto, "rb") as fh:
            magic = fh.read(7)
    except OSError as exc:
        raise CliError(f"--onto: cannot read {args.onto}: {exc.strerror or _one_line(exc)}") from None
    if not magic.startswith(_BLEND_MAGIC):
        raise CliError(f"--onto: {args.onto} is not a .blend file")
    try:
        bpy.ops.wm.open_mainfile(filepath=str(Path(args.onto).resolve()), load_ui=False)
    except RuntimeError as exc:
        reason = _one_line(exc).removeprefix("Error: ")
        raise CliError(f"--onto: cannot open {args.onto}: {reason}") from None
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
    return ob


def _import_clips(ctx, args, ob, report):
    """Import the reaction (as a new armature when ``ob`` is None) and the walk (and the
    ``--idle`` clip) onto it; returns ``(object, walk action, reaction action, idle
    action or None)``.  CliError naming the clip."""
    from ..painanim.bvh import BvhError
    from . import bvh_import

    onto = f"{ob.name!r} from --onto" if ob is not None else ""

    def load(flag, path, **kw):
        try:
            return bvh_import.load(ctx, path, fps_mode="RESAMPLE", report=report, **kw)
        except (BvhError, OSError) as exc:
            raise CliError(f"--idle: {_one_line(exc)}" if flag == "--idle" else _one_line(exc)) from None
        except (ValueError, ArithmeticError, MemoryError) as exc:
            where = f" onto the armature {onto}" if kw.get("target") is not None else ""
            raise CliError(f"{flag} {path}: cannot import{where}: {_one_line(exc)}") from None

    if ob is None:
        ob, reaction = load("--reaction", args.reaction, rotation_mode="QUATERNION", action_name="Reaction")
        ob.name = "PainAnim"
        onto = f"made from --reaction {args.reaction}"
    else:
        _, reaction = load("--reaction", args.reaction, target=ob, action_name="Reaction")
    _, walk = load("--walk", args.walk, target=ob, action_name="Walk")
    idle = load("--idle", args.idle, target=ob, action_name="Idle")[1] if args.idle else None
    return ob, walk, reaction, idle


def bake_one(args, settings, *, report=None) -> dict:
    """One walk + reaction -> one saved .blend (in this process).  Returns the report.

    Every output is checked before anything is baked (:func:`check_outputs`) and written
    through :class:`Staged`.  Raises CliError for bad input, BakeFailed when the bake
    or a write fails."""
    import bpy

    from . import bake, scene

    check_outputs(_single_outputs(args), _inputs(args, [args.walk]), overwrite=args.overwrite)
    report = report or _print_report
    if args.onto:
        ob = _open_onto(args)
    else:
        bpy.ops.wm.read_homefile(use_empty=True)
        scene.set_scene_fps(bpy.context.scene, args.fps)
        ob = None
    ctx = bpy.context
    ob, walk, reaction, idle = _import_clips(ctx, args, ob, report)
    for act in (walk, reaction, idle):
        if act is not None:
            act.use_fake_user = True
    if hasattr(ob, "painanim"):
        ob.painanim.walk_action = walk
        ob.painanim.reaction_action = reaction
        ob.painanim.idle_action = idle
    s = settings
    if s is not None:
        from ..painanim.settings import PainSettings

        s = PainSettings.from_dict(dict(s.to_dict(), fps=scene.scene_fps(ctx.scene)))
    try:
        result = bake.bake_pain(ctx, ob, walk, reaction, s, report=report, idle_action=idle)
    except bake.BakeError as exc:
        raise CliError(_bake_error(args, exc)) from None
    if hasattr(ob, "painanim"):   # what Bake Pain warns about in the UI: no hit found, a clip's rate
        from .ops_pain import bake_warnings

        for why in bake_warnings(ob.painanim, result, scene.scene_fps(ctx.scene)):
            report({"WARNING"}, why)
    if args.mannequin:
        from . import mannequin

        mannequin.build(ctx, ob)
    rep = bake.report_json(result)
    rep["output"] = str(Path(args.out).absolute())
    _write_outputs(ctx, ob, args, result, rep)
    return rep


def _bake_error(args, exc) -> str:
    """The line a failed bake prints: the option an idle clip's problem comes from first."""
    line = _one_line(exc)
    for prefix, flag in (("setting 'idle_range'", "--idle-range"), ("idle clip", f"--idle {args.idle}"),
                         ("Idle Clip: ", f"--idle {args.idle}")):
        if args.idle and line.startswith(prefix):
            return f"{flag}: {line.removeprefix('Idle Clip: ')}"
    return f"bake failed: {line}"


def _write_outputs(ctx, ob, args, result, rep) -> None:
    """Save the .blend, the report, the preview and the contact sheet under temporary
    names, then rename them all into place (none of them if any failed)."""
    import bpy

    from . import preview

    staged = Staged()
    try:
        bpy.ops.wm.save_as_mainfile(filepath=str(staged.path(args.out)), check_existing=False)
        if args.report:
            staged.path(args.report).write_text(json.dumps(rep, indent=1))
        if args.preview:
            preview.render_movie(ctx, ob, staged.path(args.preview), result)
        if args.contact_sheet:
            frames, labels = sheet_frames(result, frame_start=1)
            preview.contact_sheet(ctx, ob, staged.path(args.contact_sheet), frames, labels)
        staged.commit()
    except (OSError, RuntimeError) as exc:
        raise BakeFailed(f"writing the outputs failed: {_one_line(exc)}") from None
    finally:
        staged.discard()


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


# ------------------------------------------------------------------------------------
# A folder of walks
# ------------------------------------------------------------------------------------

def _worker_command(args, walk: Path, out: Path, report: Path = None) -> list:
    """The command that bakes one walk in a fresh process (same binary, same command)."""
    import bpy

    rest = ["bake", "--walk", str(walk), "--reaction", args.reaction, "--out", str(out), "--fps", str(args.fps)]
    for opt in ("onto", "armature", "settings", "event", "reaction_range", "loop_range", "walk_range", "idle",
                "idle_range"):
        v = getattr(args, opt)
        if v:
            rest += [f"--{opt.replace('_', '-')}", v]
    if args.mannequin:
        rest.append("--mannequin")
    if report:
        rest += ["--report", str(report)]
    if args.overwrite:
        rest.append("--overwrite")
    if bpy.app.binary_path:
        return [bpy.app.binary_path, "-b", "--python-exit-code", "1", "-c", "painanim"] + rest
    batch = Path(__file__).resolve().parents[1] / "tools" / "painanim_batch.py"
    return [sys.executable, str(batch)] + rest


def _folder_jobs(args) -> list:
    """``[(walk, out .blend, out .json)]`` for a folder of walks, every output checked
    (:func:`check_outputs`, outputs differing only by letter case refused)."""
    try:
        walks = sorted(p for p in Path(args.walk).iterdir() if p.suffix.lower() == ".bvh" and p.is_file())
    except OSError as exc:
        raise CliError(f"--walk: cannot list {args.walk}: {exc.strerror or _one_line(exc)}") from None
    if not walks:
        raise CliError(f"--walk: no .bvh files in {args.walk}")
    if args.preview or args.contact_sheet:
        raise CliError("--preview and --contact-sheet work with one walk file, not a directory")
    out_dir = Path(args.out)
    if out_dir.suffix.lower() == ".blend" or out_dir.is_file():
        raise CliError("--out must be a directory when --walk is a directory")
    jobs, by_stem = [], {}
    for walk in walks:
        key = walk.stem.casefold()
        if key in by_stem:
            raise CliError(f"--walk: {by_stem[key].name} and {walk.name} in {args.walk} would both be baked "
                           f"to {out_dir / (walk.stem + '.blend')} (names differing only in case)")
        by_stem[key] = walk
        jobs.append((walk, out_dir / (walk.stem + ".blend"), out_dir / (walk.stem + ".json")))
    outputs = [(f"--out ({w.name})", p) for w, b, j in jobs for p in (b, j)]
    if args.report:
        outputs.append(("--report", args.report))
    check_outputs(outputs, _inputs(args, walks), overwrite=args.overwrite)
    return jobs


def bake_directory(args, settings) -> int:
    """Bake every walk of the folder ``--walk`` in worker processes; returns the exit code."""
    jobs_list = _folder_jobs(args)
    jobs = min(args.jobs or _cores(), len(jobs_list))
    reports = {}

    def run(job):
        walk, out, rep = job
        proc = subprocess.run(_worker_command(args, walk, out, rep), capture_output=True, text=True)
        tail = (proc.stderr.strip().splitlines() or [f"exit code {proc.returncode}"])[-1]
        return walk, out, proc.returncode, rep, tail

    failed = 0
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        for walk, out, code, rep, tail in pool.map(run, jobs_list):
            if code == 0 and rep.exists():
                reports[walk.name] = json.loads(rep.read_text())
                print(f"Info: {walk.name}: baked -> {out}")
            else:
                failed += 1
                reports[walk.name] = {"error": tail}
                print(f"Error: {walk.name}: {tail}", file=sys.stderr)
    if args.report:
        staged = Staged()
        try:
            staged.path(args.report).write_text(json.dumps(reports, indent=1))
            staged.commit()
        except OSError as exc:
            raise BakeFailed(f"writing {args.report} failed: {_one_line(exc)}") from None
        finally:
            staged.discard()
    print(f"Info: baked {len(jobs_list) - failed} of {len(jobs_list)} walks on {jobs} processes")
    return 1 if failed else 0


def cli_main(argv) -> int:
    """Entry point for ``blender -c painanim`` (and the bpy-module script); returns the
    exit code (0, 1 a bake failed, 2 bad input), a one-line reason on stderr."""
    try:
        try:
            args = _parser().parse_args(list(argv))
        except SystemExit as exc:         # --help
            return int(exc.code or 0)
        _check_inputs(args)
        _check_renderer(args)
        settings = with_ranges(with_event(load_settings(args.settings), args.event), args)
        if Path(args.walk).is_dir():
            return bake_directory(args, settings)
        bake_one(args, settings)
        return 0
    except CliError as exc:
        print(f"painanim: error: {exc}", file=sys.stderr)
        return 2
    except BakeFailed as exc:
        print(f"painanim: error: {exc}", file=sys.stderr)
        return 1
    except Exception as exc:
        if os.environ.get("PAINANIM_DEBUG"):
            raise
        print(f"painanim: error: unexpected {type(exc).__name__}: {_one_line(exc)}", file=sys.stderr)
        return 1
