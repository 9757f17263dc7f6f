"""BVH reader and writer (Biovision Hierarchy), numpy only.

``read(path)`` returns the motion exactly as the file states it: file units, file axes
(``up="Y"``, ``unit="file"``), the file's rotation orders per joint.  It follows
Blender's importer (``io_anim_bvh``) wherever the format is loose, so poses agree with
``bpy.ops.import_anim.bvh``:

* a joint with position channels takes them as its local translation (replacing its
  OFFSET); a missing position axis reads as 0;
* any rotation channel order per joint, 3- and 6-channel joints, ``End Site``;
* several ``ROOT`` blocks (several figures): joint 0 and further roots;
* names with spaces are joined with "_", duplicate names get ".001", ".002", ...;
* tabs, CRLF or lone CR line ends, blank lines, exponent notation, a UTF-8 byte-order
  mark, UTF-16 text with one;
* a ``Frames:`` count that disagrees with the motion lines: the lines win, with a
  warning;
* a ``Frame Time`` printed rounded (0.0333333) gives the integer rate it was rounded
  from (30 fps, not 30.00003).

Anything malformed raises :class:`BvhError` naming the file, the line and what was
expected, and so does a number the rest of the code could not use (docs/design.md §11):
NaN or infinity anywhere; an OFFSET, End Site OFFSET or position channel beyond
``MAX_COORDINATE`` (1e7 file units; the error names the column and channel); a
``Frame Time`` outside 1e-4 .. 10 s; a file whose joints x frames would outgrow its
text (only joints without channels can).  Reading takes time and memory linear in
the size of the file, thousands of duplicate names included.

``write(motion, path)`` writes the channels the skeleton states, so
``read(write(m))`` equals ``m`` within 1e-6.
"""

from __future__ import annotations

import array
import bisect
import decimal
import itertools
import math
import os
import re
import sys
import warnings
from dataclasses import dataclass, field

import numpy as np

from . import quat
from .motion import Motion, Skeleton

_AXES = "XYZ"
# Only CR, LF and CRLF end a line: str.splitlines also breaks at \x0b, \x0c, \x1c-\x1e,
# \x85 (NEL in latin-1 text), which shifted the line numbers errors report.
_LINE_END = re.compile(r"\r\n|\r|\n")
_LINE_END_BYTES = re.compile(rb"\r\n|\r|\n")

# What the reader accepts (docs/design.md §11).  Offsets and position channels within
# +-1e7 file units (10 km in centimetres): a world coordinate is a sum of at most one
# such value per joint, far from overflowing even float32, and any real capture is far
# inside.  Rotations: any finite angle.  Frame times 0.1 ms to 10 s (10000 to 0.1 fps).
MAX_COORDINATE = 1e7
MIN_FRAME_TIME, MAX_FRAME_TIME = 1e-4, 10.0
# Joints x frames a file may state beyond one per character of its text (see _check_size).
MAX_JOINT_FRAMES_FREE = 2**20


class BvhError(ValueError):
    """A malformed BVH file: ``path``, 1-based ``line`` and the message say what and where."""

    def __init__(self, path, line, message):
        self.path = os.fspath(path) if path is not None else "<bvh>"
        self.line = line
        self.message = message
        where = f"{self.path}, line {line}" if line else self.path
        super().__init__(f"{where}: {message}")


class BvhWarning(UserWarning):
    pass


def _warn_at_caller(msg):
    """Warn pointing at the first frame outside this module (the script that read)."""
    frame, level = sys._getframe(0), 1
    while frame is not None and frame.f_globals.get("__name__") == __name__:
        frame, level = frame.f_back, level + 1
    warnings.warn(msg, BvhWarning, stacklevel=level)


class _Lines:
    """The file's lines, one at a time (never all of them as a list): the tokens of the
    next non-blank line with its 1-based number, or the rest of the file."""

    def __init__(self, path, text):
        self.path = path
        # Only CR, LF and CRLF end a line (str.splitlines also splits at form feeds and
        # \x85): each becomes one LF, so the line numbers stay.
        self.text = text if "\r" not in text else _LINE_END.sub("\n", text)
        self.offset = 0  # where the next line starts
        self.lineno = 1  # its 1-based number; at the end, one past the last line

    def peek(self):
        """``(tokens, line)`` of the next non-blank line (blank ones are passed for good),
        or ``(None, line)`` at the end of the file."""
        text = self.text
        while self.offset < len(text):
            end = text.find("\n", self.offset)
            if end < 0:
                end = len(text)
            tokens = text[self.offset:end].split()
            if tokens:
                self._after = end + 1
                return tokens, self.lineno
            self.offset, self.lineno = end + 1, self.lineno + 1
        return None, self.lineno

    def next(self, expected):
        """``(tokens, line)`` of the next non-blank line, consumed; BvhError at the end."""
        tokens, lineno = self.peek()
        if tokens is None:
            raise BvhError(self.path, lineno, f"expected {expected}, found the end of the file")
        self.offset, self.lineno = self._after, lineno + 1
        return tokens, lineno

    def rest(self):
        """``(line number, text)`` of every line from the next one to the end, blank ones
        included, made as they are asked for; consumes nothing."""
        text, start, lineno = self.text, self.offset, self.lineno
        while start < len(text):
            end = text.find("\n", start)
            if end < 0:
                end = len(text)
            yield lineno, text[start:end]
            start, lineno = end + 1, lineno + 1

    def error(self, lineno, msg):
        return BvhError(self.path, lineno, msg)


def _number_error(lines, lineno, what, token):
    """The BvhError for a token of ``what`` that is not a (finite) number."""
    if not _is_float(token):
        return lines.error(lineno, f"expected a number in {what}, found {token[:40]!r}")
    return lines.error(lineno, f"expected finite numbers in {what}, found {token[:40]}")


def _floats(lines, tokens, lineno, count, what, bound=None, finite=True):
    """``count`` numbers from ``tokens`` (a list of floats), finite unless ``finite`` is
    false; raises BvhError.  ``bound``: the largest magnitude allowed, or None.
    """
    if len(tokens) != count:
        raise lines.error(lineno, f"expected {what} ({count} numbers), found {len(tokens)}")
    try:
        vals = [float(t) for t in tokens]
    except ValueError:
        raise _number_error(lines, lineno, what, next(t for t in tokens if not _is_float(t))) from None
    if not finite:
        return vals
    for v, t in zip(vals, tokens):
        if not math.isfinite(v):
            raise _number_error(lines, lineno, what, t)
        if bound is not None and abs(v) > bound:
            raise lines.error(lineno, f"expected numbers from -{bound:g} to {bound:g} file units in {what}, "
                                      f"found {t[:40]}")
    return vals


def _is_float(token):
    try:
        float(token)
        return True
    except ValueError:
        return False


def read(path, *, report=None) -> Motion:
    """Read a BVH file into a :class:`Motion` in the file's own axes and units.

    ``report(kind_set, message)`` receives warnings (as Blender operators take them);
    without it they go to :mod:`warnings` as :class:`BvhWarning`.  Raises
    :class:`BvhError` for a malformed file and ``OSError`` if it cannot be read.
    """
    return read_channels(path, report=report).to_motion()


def read_channels(path, *, report=None) -> Channels:
    """Read a BVH file's skeleton and raw channel values (:class:`Channels`); see :func:`read`."""
    with open(path, "rb") as fh:
        data = fh.read()
    return parse_channels(data, path=path, report=report)


def parse(data, *, path="<bvh>", report=None) -> Motion:
    """Parse BVH text (``str`` or ``bytes``); see :func:`read`."""
    return parse_channels(data, path=path, report=report).to_motion()


def parse_channels(data, *, path="<bvh>", report=None) -> Channels:
    """Parse BVH text (``str`` or ``bytes``) into :class:`Channels`; see :func:`read`.

    Raises :class:`BvhError`; does not mutate ``data``.  Time and memory are linear in
    the size of the text.
    """
    text = _decode(data, path)
    lines = _Lines(path, text)
    warn_list = []
    tokens, lineno = lines.next("HIERARCHY")
    if tokens[0].upper() != "HIERARCHY":
        raise lines.error(lineno, f"expected HIERARCHY, found {tokens[0][:40]!r}")
    h = _read_hierarchy(lines)
    declared, frames_line, fps = _read_header(lines)
    values = _read_values(lines, h)
    n_frames = len(values)
    _check_size(lines, frames_line, len(h.names), n_frames, len(text))
    if declared != n_frames:
        msg = (f"{os.path.basename(os.fspath(path))}: header says Frames: {declared} but the file has "
               f"{n_frames} frame lines; using {n_frames}")
        warn_list.append(msg)
        if report is not None:
            report({"WARNING"}, msg)
        else:
            _warn_at_caller(msg)
    end_sites = np.full((len(h.names), 3), np.nan)
    for j, e in h.end_sites.items():
        end_sites[j] = e
    skel = Skeleton(h.names, np.array(h.parents, dtype=np.int64), np.array(h.offsets, dtype=float).reshape(-1, 3),
                    end_sites, h.orders, h.has_pos, h.kinds)
    stem = os.path.splitext(os.path.basename(os.fspath(path)))[0] if path else ""
    return Channels(skel, values, fps, name=stem, warnings=warn_list)


def _decode(data, path) -> str:
    """The text of ``data`` (``str``, or ``bytes``: UTF-16 with a byte-order mark, UTF-8,
    else latin-1), without a UTF-8 byte-order mark; BvhError for binary data."""
    if isinstance(data, bytes):
        if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
            # UTF-16 with a byte-order mark (some Windows tools write it).
            try:
                data = data.decode("utf-16").encode("utf-8")
            except UnicodeDecodeError:
                raise BvhError(path, 1, "expected UTF-16 text after the byte-order mark, found invalid data") from None
        nul = data.find(b"\x00")
        if nul >= 0:
            raise BvhError(path, len(_LINE_END_BYTES.split(data[:nul])), "expected text, found binary data (NUL byte)")
        try:
            text = data.decode("utf-8")
        except UnicodeDecodeError:
            text = data.decode("latin-1")
    else:
        text = data
        nul = text.find("\x00")
        if nul >= 0:
            raise BvhError(path, len(_LINE_END.split(text[:nul])), "expected text, found binary data (NUL character)")
    if text.startswith("\ufeff"):
        text = text[1:]  # a UTF-8 byte-order mark
    return text


class _Hierarchy:
    """The joints read so far while the hierarchy is parsed: per joint its name, parent,
    OFFSET (3 values in ``offsets``), rotation order, whether it has position channels,
    its channel kinds (0..2 position X/Y/Z, 3..5 rotation X/Y/Z) and its first column;
    the End Site OFFSETs by joint.  Compact (arrays, shared strings): a file of
    thousands of tiny joints takes a few times its size."""

    def __init__(self):
        self.names, self.orders, self.has_pos, self.kinds = [], [], [], []
        self.parents, self.first_column = array.array("q"), array.array("q")
        self.offsets = array.array("d")
        self.end_sites = {}
        self.column = 0  # channel columns so far
        self.stack = []  # open blocks: joint indices; -2 marks an End Site block
        self.taken = set()  # names given so far
        self.next_suffix = {}  # name -> the first suffix number not yet tried for it

    def unique_name(self, name):
        """``name``, or ``name.001``, ``name.002``, ... the first one not yet given (as
        Blender's importer names duplicates), recorded as given.

        Names only ever get taken, so the first free suffix of a name never goes down:
        each call starts where the last one for that name stopped, which keeps a file
        with n duplicates at O(n) tries (not O(n^2)).
        """
        taken = self.taken
        if name in taken:
            base, k = name, self.next_suffix.get(name, 1)
            while (name := "%s.%03d" % (base, k)) in taken:
                k += 1
            self.next_suffix[base] = k + 1
        taken.add(name)
        return name


def _read_hierarchy(lines) -> _Hierarchy:
    """Read from the first ROOT to MOTION (consumed); returns the joints; raises BvhError."""
    h = _Hierarchy()
    tokens, lineno = lines.next("ROOT")
    if tokens[0].upper() != "ROOT":
        raise lines.error(lineno, f"expected ROOT, found {tokens[0][:40]!r}")
    stack = h.stack
    while True:
        key = tokens[0].upper()
        if key in ("ROOT", "JOINT"):
            if key == "ROOT" and stack:
                raise lines.error(lineno, "expected JOINT, End Site or '}' inside a block, found ROOT")
            if key == "JOINT" and not stack:
                raise lines.error(lineno, "expected ROOT or MOTION after the ROOT's closing '}', found JOINT")
            if stack and stack[-1] == -2:
                raise lines.error(lineno, "expected '}' closing the End Site, found JOINT")
            _read_joint(lines, h, tokens, lineno)
        elif key == "END":
            _read_end_site(lines, h, tokens, lineno)
        elif tokens == ["}"]:
            if not stack:
                raise lines.error(lineno, "expected MOTION, found an extra '}'")
            stack.pop()
            if not stack:
                # A ROOT block closed: MOTION, or another figure's ROOT (as Blender reads them).
                tokens, lineno = lines.next("MOTION")
                if tokens[0].upper() == "ROOT":
                    continue
                if tokens[0].upper() != "MOTION":
                    raise lines.error(lineno, f"expected ROOT or MOTION, found {tokens[0][:40]!r}")
                return h
        elif key == "MOTION":
            raise lines.error(lineno, f"expected '}}' closing {len(stack)} open block(s) before MOTION")
        else:
            raise lines.error(lineno, f"expected JOINT, End Site, '}}' or MOTION, found {tokens[0][:40]!r}")
        tokens, lineno = lines.next("JOINT, End Site, '}' or MOTION")


def _read_joint(lines, h, tokens, lineno):
    """Read a ROOT/JOINT header, '{', OFFSET and CHANNELS into ``h`` (the block stays open)."""
    key = tokens[0].upper()
    if len(tokens) < 2:
        raise lines.error(lineno, f"expected a name after {tokens[0]}")
    name = h.unique_name("_".join(tokens[1:]))
    t, ln = lines.next("'{'")
    if t != ["{"]:
        raise lines.error(ln, f"expected '{{' after {key} {name[:40]}, found {' '.join(t)[:40]!r}")
    t, ln = lines.next("OFFSET")
    if t[0].upper() != "OFFSET":
        raise lines.error(ln, f"expected OFFSET for joint {name[:40]}, found {t[0][:40]!r}")
    off = _floats(lines, t[1:], ln, 3, f"the OFFSET of {name[:40]}", MAX_COORDINATE)
    t, ln = lines.next("CHANNELS")
    if t[0].upper() != "CHANNELS":
        raise lines.error(ln, f"expected CHANNELS for joint {name[:40]}, found {t[0][:40]!r}")
    kinds, order, pos = _read_channel_names(lines, t, ln)
    h.first_column.append(h.column)
    h.column += len(kinds)
    h.names.append(name)
    h.parents.append(h.stack[-1] if h.stack else -1)
    h.offsets.extend(off)
    h.orders.append(sys.intern(order))
    h.has_pos.append(pos)
    h.kinds.append(kinds)
    h.stack.append(len(h.names) - 1)


def _read_channel_names(lines, t, ln):
    """A CHANNELS line's ``(channel kinds, rotation order, has position channels)``;
    kinds 0..2 are position X/Y/Z, 3..5 rotation X/Y/Z.  Raises BvhError."""
    try:
        n_ch = int(t[1])
    except (IndexError, ValueError):
        raise lines.error(ln, "expected a channel count after CHANNELS") from None
    if n_ch not in (0, 3, 6):
        raise lines.error(ln, f"expected 3 or 6 channels, found {t[1][:40]}")
    ch_names = t[2:]
    if n_ch != len(ch_names):
        raise lines.error(ln, f"expected {n_ch} channel names as CHANNELS states, found {len(ch_names)}")
    kinds, order, pos = [], "", False
    for c in ch_names:
        cl = c.lower()
        if len(cl) == 9 and cl[0] in "xyz" and cl[1:] == "position":
            kinds.append("xyz".index(cl[0]))
            pos = True
        elif len(cl) == 9 and cl[0] in "xyz" and cl[1:] == "rotation":
            if cl[0].upper() in order:
                raise lines.error(ln, f"expected each rotation axis once, found {c} twice")
            kinds.append(3 + "xyz".index(cl[0]))
            order += cl[0].upper()
        else:
            raise lines.error(ln, f"expected X/Y/Z position or rotation channel names, found {c[:40]!r}")
    if order and len(order) != 3:
        # Fill the missing axes in XYZ order; their angle is 0 on every frame.
        order += "".join(a for a in _AXES if a not in order)
    return kinds, order, pos


def _read_end_site(lines, h, tokens, lineno):
    """Read 'End Site', '{' and its OFFSET into ``h`` (the block stays open)."""
    stack = h.stack
    if len(tokens) < 2 or tokens[1].upper() != "SITE":
        raise lines.error(lineno, f"expected 'End Site', found {' '.join(tokens)[:40]!r}")
    if not stack or stack[-1] < 0:
        raise lines.error(lineno, "expected an End Site inside a joint")
    t, ln = lines.next("'{'")
    if t != ["{"]:
        raise lines.error(ln, f"expected '{{' after End Site, found {' '.join(t)[:40]!r}")
    t, ln = lines.next("OFFSET")
    if t[0].upper() != "OFFSET":
        raise lines.error(ln, f"expected OFFSET in End Site, found {t[0][:40]!r}")
    h.end_sites[stack[-1]] = _floats(lines, t[1:], ln, 3, "the End Site OFFSET", MAX_COORDINATE)
    stack.append(-2)


def _read_header(lines):
    """The 'Frames:' and 'Frame Time:' lines: ``(declared frames, Frames: line, fps)``."""
    t, frames_line = lines.next("'Frames:'")
    if t[0].lower() != "frames:" or len(t) != 2:
        raise lines.error(frames_line, f"expected 'Frames: <count>', found {' '.join(t)[:40]!r}")
    try:
        declared = int(t[1])
    except ValueError:
        raise lines.error(frames_line, f"expected an integer frame count, found {t[1][:40]!r}") from None
    t, ln = lines.next("'Frame Time:'")
    if len(t) != 3 or t[0].lower() != "frame" or t[1].lower() != "time:":
        raise lines.error(ln, f"expected 'Frame Time: <seconds>', found {' '.join(t)[:40]!r}")
    frame_time = _floats(lines, t[2:], ln, 1, "the frame time")[0]
    if not MIN_FRAME_TIME <= frame_time <= MAX_FRAME_TIME:
        raise lines.error(ln, f"expected a positive frame time from {MIN_FRAME_TIME:g} to {MAX_FRAME_TIME:g} "
                              f"seconds, found {t[2][:40]}")
    return declared, frames_line, _frame_rate(frame_time, t[2])


def _frame_rate(frame_time, token):
    """Frames per second for a ``frame_time`` (within the allowed range) printed as ``token``.

    Frame times are printed rounded (0.0333333, 0.0083333): an integer rate whose frame
    time rounds to the printed digits is the rate meant, not 30.00003 (which made
    resampling to 30 fps interpolate every frame and drop the last one).
    """
    fps = 1.0 / frame_time
    try:
        exponent = decimal.Decimal(token).as_tuple().exponent
    except decimal.InvalidOperation:  # a number float() reads and Decimal does not
        return fps
    half_digit = 0.5 * 10.0 ** exponent  # exponent <= 1 for a value in the range
    if round(fps) > 0 and half_digit < 1e-4 * frame_time and abs(1.0 / round(fps) - frame_time) <= half_digit:
        fps = float(round(fps))
    return fps


def _read_values(lines, h) -> np.ndarray:
    """The motion lines (the rest of the file, blank lines skipped) as ``(F, C)`` floats,
    checked: finite, position channels within ``MAX_COORDINATE``.  Raises BvhError."""
    if not any(s and not s.isspace() for _, s in lines.rest()):
        end = lines.lineno
        for lineno, _ in lines.rest():
            end = lineno + 1
        raise BvhError(lines.path, end, "expected at least one frame of motion data, found none")
    column = h.column
    if column:
        try:
            # numpy's C reader skips blank lines and checks that every line has the same
            # number of values (a total count alone lets a short line and a long one
            # cancel out).
            values = np.loadtxt((s for _, s in lines.rest()), dtype=float, comments=None, ndmin=2)
        except ValueError:
            values = None
        if values is not None and values.shape[1] == column:
            pos_cols = [c for c, kind in enumerate(itertools.chain.from_iterable(h.kinds)) if kind < 3]
            if np.isfinite(values).all() and not (np.abs(values[:, pos_cols]) > MAX_COORDINATE).any():
                return values
    # Slow path: says which line is wrong (the first in the file), and reads what
    # float() reads but numpy does not ("1_0"), as Blender's importer would.  Rows are
    # kept only once checked, so a file of short lines cannot make it allocate more
    # than the values it holds.
    bounds = [sys.float_info.max] * column  # any finite rotation
    for c, kind in enumerate(itertools.chain.from_iterable(h.kinds)):
        if kind < 3:
            bounds[c] = MAX_COORDINATE
    buf = array.array("d")
    for lineno, s in lines.rest():
        tokens = s.split()
        if tokens:
            row = _floats(lines, tokens, lineno, column, "one frame of channel values", finite=False)
            if not all(abs(v) <= b for v, b in zip(row, bounds)):  # NaN, inf or beyond a bound
                c = next(c for c, (v, b) in enumerate(zip(row, bounds)) if not abs(v) <= b)
                raise _value_error(lines, h, lineno, c, row[c])
            buf.extend(row)
    return np.array(buf, dtype=float).reshape(-1, column)


def _value_error(lines, h, lineno, col, value):
    """The BvhError for channel value ``value`` in column ``col`` (0-based) at ``lineno``."""
    joint = bisect.bisect_right(h.first_column, col) - 1  # the last joint starting at or before col
    kind = h.kinds[joint][col - h.first_column[joint]]
    where = f"column {col + 1} ({h.names[joint][:40]} {_AXES[kind % 3]}{'position' if kind < 3 else 'rotation'})"
    if not math.isfinite(value):
        return lines.error(lineno, f"expected finite numbers in one frame of channel values, found {value} in {where}")
    return lines.error(lineno, f"expected positions from -{MAX_COORDINATE:g} to {MAX_COORDINATE:g} file units, "
                               f"found {value:g} in {where}")


def _check_size(lines, frames_line, n_joints, n_frames, size):
    """Refuse a file whose motion (joints x frames) would outgrow its text: only joints
    without channels can do that (a joint with channels spends at least 6 characters of
    text per frame), so this bounds the memory :meth:`Channels.to_motion` takes."""
    limit = size + MAX_JOINT_FRAMES_FREE
    if n_joints * n_frames > limit:
        raise lines.error(frames_line, f"expected at most {limit} joints x frames for a file of {size} characters, "
                                       f"found {n_joints} joints x {n_frames} frames")


@dataclass(eq=False)
class Channels:
    """A BVH file as it is written: the skeleton and one row of channel values per frame.

    ``values (F, C)``: the MOTION lines, file units and degrees, the columns in the
    order the CHANNELS lines list them (``skeleton.channel_layout`` says which joint and
    channel each is).  :meth:`to_motion` turns it into a :class:`Motion` (file space);
    the importer also converts it straight to bone channels (:mod:`painanim.pose`).
    """

    skeleton: Skeleton
    values: np.ndarray
    fps: float
    name: str = ""
    warnings: list = field(default_factory=list)

    @property
    def num_frames(self) -> int:
        return len(self.values)

    def joint_columns(self):
        """Per joint: ``(position_columns (3,), rotation_columns (3,))`` into ``values``,
        axes X/Y/Z for positions and in the joint's rotation order for rotations; -1
        where the file has no such channel (it reads as 0)."""
        skel = self.skeleton
        out = []
        column = 0
        for j, kinds in enumerate(skel.channel_layout):
            pos = [-1, -1, -1]
            rot = [-1, -1, -1]
            order = skel.rot_orders[j]
            for kind in kinds:
                if kind < 3:
                    pos[kind] = column
                else:
                    rot[order.index(_AXES[kind - 3])] = column
                column += 1
            out.append((pos, rot))
        return out

    def rest_motion(self) -> Motion:
        """The skeleton at rest as a one-frame Motion (for scale guesses and conversions)."""
        skel = self.skeleton
        J = len(skel)
        return Motion(skel, np.broadcast_to(skel.offsets, (1, J, 3)).copy(),
                      np.tile([1.0, 0.0, 0.0, 0.0], (1, J, 1)), fps=self.fps, up="Y", unit="file",
                      forward="Z", name=self.name)

    def to_motion(self) -> Motion:
        """The motion in the file's axes and units (rotations as quaternions)."""
        skel = self.skeleton
        F, J = self.num_frames, len(skel)
        values = self.values
        cols = self.joint_columns()
        if any(c < 0 for j, (pos, rot) in enumerate(cols) if skel.rot_orders[j] for c in rot) or any(
                c < 0 for j, (pos, _) in enumerate(cols) if skel.position_channels[j] for c in pos):
            # A channel the file leaves out reads as 0: an extra zero column stands in.
            values = np.concatenate((values, np.zeros((F, 1))), axis=1)
        translations = np.broadcast_to(skel.offsets, (F, J, 3)).copy()
        pos_joints = [j for j in range(J) if skel.position_channels[j]]
        if pos_joints:
            translations[:, pos_joints] = values[:, [cols[j][0] for j in pos_joints]]
        rotations = np.zeros((F, J, 4))
        rotations[..., 0] = 1.0
        by_order = {}
        for j, order in enumerate(skel.rot_orders):
            if order:
                by_order.setdefault(order, []).append(j)
        for order, joints in by_order.items():
            angles = np.radians(values[:, [cols[j][1] for j in joints]])
            rotations[:, joints] = quat.from_euler(angles, order)
        return Motion(skel, translations, rotations, fps=self.fps, up="Y", unit="file",
                      forward="Z", name=self.name, warnings=list(self.warnings))


def _fmt(a):
    return np.char.mod("%.10g", a)


def write(motion: Motion, path) -> None:
    """Write ``motion`` as a BVH file.

    Each joint gets the channels its skeleton states (position channels where
    ``position_channels`` is set, rotations in ``rot_orders``, ZXY where empty).  The
    motion is written in its own axes and units; convert first for another space.
    """
    skel = motion.skeleton
    layout = skel.channel_layout
    J = len(skel)
    out = ["HIERARCHY"]
    children = [[] for _ in range(J)]
    for j in range(1, J):
        if skel.parents[j] >= 0:
            children[skel.parents[j]].append(j)
    # The file lists joints depth first; the data columns must follow that order even when
    # the skeleton's own order is another valid one (children appended after other joints).
    dfs = []
    stack = [int(r) for r in np.nonzero(skel.parents < 0)[0]][::-1]
    while stack:
        j = stack.pop()
        dfs.append(j)
        stack.extend(children[j][::-1])
    columns = []  # (joint, kind), in file order
    orders = [skel.rot_orders[j] or "ZXY" for j in range(J)]
    for j in dfs:
        order = orders[j]
        if layout is not None and layout[j] and skel.rot_orders[j]:
            kinds = list(layout[j])
        else:
            kinds = ([0, 1, 2] if skel.position_channels[j] else []) + [3 + _AXES.index(a) for a in order]
        columns.extend((j, k) for k in kinds)

    def emit(j, depth):
        ind = "\t" * depth
        out.append(f"{ind}{'ROOT' if skel.parents[j] < 0 else 'JOINT'} {skel.names[j]}")
        out.append(ind + "{")
        o = skel.offsets[j]
        out.append(f"{ind}\tOFFSET {o[0]:.10g} {o[1]:.10g} {o[2]:.10g}")
        kinds = [k for jj, k in columns if jj == j]
        names = [("%sposition" if k < 3 else "%srotation") % _AXES[k % 3] for k in kinds]
        out.append(f"{ind}\tCHANNELS {len(names)} {' '.join(names)}")
        for c in children[j]:
            emit(c, depth + 1)
        e = skel.end_sites[j]
        if not np.isnan(e).any():
            out.append(f"{ind}\tEnd Site")
            out.append(ind + "\t{")
            out.append(f"{ind}\t\tOFFSET {e[0]:.10g} {e[1]:.10g} {e[2]:.10g}")
            out.append(ind + "\t}")
        out.append(ind + "}")

    for root in np.nonzero(skel.parents < 0)[0]:
        emit(int(root), 0)
    F = motion.num_frames
    out.append("MOTION")
    out.append(f"Frames: {F}")
    out.append(f"Frame Time: {1.0 / motion.fps:.10g}")
    data = np.empty((F, len(columns)))
    eulers = {}
    for c, (j, k) in enumerate(columns):
        if k < 3:
            data[:, c] = motion.translations[:, j, k]
        else:
            if j not in eulers:
                eulers[j] = np.degrees(quat.to_euler(motion.rotations[:, j], orders[j]))
            data[:, c] = eulers[j][:, orders[j].index(_AXES[k - 3])]
    text = "\n".join(out) + "\n"
    rows = [" ".join(r) for r in _fmt(data)]
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write(text)
        fh.write("\n".join(rows))
        fh.write("\n")
