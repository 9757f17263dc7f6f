"""Seeded mutation test of the BVH reader (painanim.bvh).

A few thousand mutants of small real and generated BVH texts (byte flips, token swaps
and deletions, numbers replaced by huge, denormal, NaN or infinite ones, truncation,
duplicated, deleted and swapped lines, other line ends) are each parsed in a child
process capped in time and memory.  Every mutant must either read to finite arrays or
raise ``BvhError`` naming the file and a line of it; anything else (another exception,
a crash, a timeout, running out of memory) fails and names the seed and mutant index.

Reproduce one mutant:  python tests/test_bvh_fuzz.py SEED INDEX [OUT.bvh]
(prints what the reader does with it; writes the mutant to OUT.bvh if given).
"""

from __future__ import annotations

import json
import math
import os
import random
import re
import signal
import subprocess
import sys
import traceback
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
TESTS = REPO / "tests"
for _p in (str(REPO), str(TESTS)):
    if _p not in sys.path:
        sys.path.insert(0, _p)

SEEDS = (1, 2, 3, 4)
MUTANTS_PER_SEED = 750
MUTANT_SECONDS = 10  # per mutant, in the child
MEMORY_BYTES = 1 << 30  # the child's address space
BATCH_SECONDS = 300  # a whole child, a backstop for a hang in C code

NONFINITE = ["nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e400", "-1e999"]
ODD_NUMBERS = ["1e308", "-1e308", "1.7976931348623157e308", "1e-310", "5e-324", "-5e-324", "1e7", "-1e7",
               "10000000.000001", "1e9", "1e-5", "10.000001", "0", "-0", "0.0001", "1_0", "0x10", "1e",
               "99999999999999999999", "1" + "0" * 400, "0." + "0" * 400 + "1", "-", ".", "+1", "1e-300"]
JUNK = [b"{", b"}", b"\n", b"\r", b" ", b"\t", b"-", b".", b"e", b"0", b"9", b"\x00", b"\xff", b"\x85",
        b"\x0c", b"#", b"JOINT", b"End", b"ROOT", b"MOTION"]


# --------------------------------------------------------------------------------------
# The texts mutated
# --------------------------------------------------------------------------------------
def _head_of(path, frames):
    """The hierarchy and the first ``frames`` motion lines of a real file (``Frames`` fixed)."""
    lines = path.read_text().splitlines()
    m = next(i for i, s in enumerate(lines) if s.strip() == "MOTION")
    head = lines[:m + 1] + [f"Frames: {frames}", lines[m + 2]] + lines[m + 3:m + 3 + frames]
    return "\n".join(head) + "\n"


def _generated():
    """Two figures; every rotation order; 6-, 3- and 0-channel joints; End Sites; CRLF."""
    orders = ["XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"]
    out, cols = ["HIERARCHY"], []
    for fig in range(2):
        out += [f"ROOT Hips{fig}", "{", "  OFFSET 1.5 -2 3e1", "  CHANNELS 6 Xposition Yposition Zposition "
                + " ".join(f"{a}rotation" for a in orders[fig])]
        cols += ["p"] * 3 + ["r"] * 3
        for k in range(3):
            order = orders[(fig * 3 + k + 1) % 6]
            out += ["  " * (k + 1) + f"JOINT Part{fig} Seg{k}", "  " * (k + 1) + "{",
                    "  " * (k + 2) + f"OFFSET {k} {2 + k}.25 -1E-1"]
            if k == 1:
                out.append("  " * (k + 2) + "CHANNELS 0")
            else:
                out.append("  " * (k + 2) + "CHANNELS 6 Zposition " + " ".join(f"{a}rotation" for a in order)
                           + " Xposition Yposition")
                cols += ["p"] + ["r"] * 3 + ["p"] * 2
        out += ["      End Site", "      {", "        OFFSET 0 1 0", "      }"]
        out += ["  " * k + "}" for k in range(3, -1, -1)]
    rng = random.Random(7)
    rows = [" ".join(f"{rng.uniform(-50, 50):.4f}" if c == "p" else f"{rng.uniform(-180, 180):.3f}" for c in cols)
            for _ in range(4)]
    out += ["MOTION", "Frames: 4", "Frame Time: 0.0083333"] + rows
    return "\r\n".join(out) + "\r\n"


def bases():
    """``[(name, bytes)]``: the texts the mutants are made from, each a valid BVH."""
    from bvh_fixtures import GOOD

    samples, data = REPO / "sample_bvh", TESTS / "data"
    return [("good", GOOD.encode()),
            ("generated", _generated().encode()),
            ("cmu_head", _head_of(samples / "walk_cmu_131_01.bvh", 3).encode()),
            ("boxing_head", _head_of(samples / "reaction_boxing_hit_fall_getup.bvh", 3).encode()),
            # A still joint_Root above the Hips, tabs after the header words.
            ("bandai_head", _head_of(data / "bandai" / "bandai_d1_byebye_wave.bvh", 2).encode()),
            ("lafan1_head", _head_of(data / "lafan1" / "push1_subject2.bvh", 2).encode().replace(b"\n", b"\r\n"))]


# --------------------------------------------------------------------------------------
# Mutations: each takes (rng, data) and returns (data, what must happen): the 1-based
# line the BvhError must name, "read" when the text stays valid, or None (either)
# --------------------------------------------------------------------------------------
_TOKEN = re.compile(rb"\S+")


def _line_of(data, offset):
    """1-based line (CR, LF, CRLF end lines) of byte ``offset``."""
    return len(re.findall(rb"\r\n|\r|\n", data[:offset])) + 1


def _tokens(data):
    return [m.span() for m in _TOKEN.finditer(data)]


def _is_number(token):
    try:
        float(token)
        return True
    except ValueError:
        return False


def flip_bytes(rng, data):
    data = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        i = rng.randrange(len(data))
        data[i] = rng.randrange(256) if rng.random() < 0.5 else data[i] ^ (1 << rng.randrange(8))
    return bytes(data), None


def insert_junk(rng, data):
    i = rng.randrange(len(data) + 1)
    return data[:i] + rng.choice(JUNK) + data[i:], None


def swap_tokens(rng, data):
    spans = _tokens(data)
    if len(spans) < 2:
        return data, None
    (a, b), (c, d) = sorted(rng.sample(spans, 2))
    return data[:a] + data[c:d] + data[b:c] + data[a:b] + data[d:], None


def delete_token(rng, data):
    spans = _tokens(data)
    if not spans:
        return data, None
    a, b = rng.choice(spans)
    return data[:a] + data[b:], None


def replace_number(rng, data):
    """A number replaced by an odd or non-finite one; a non-finite one in a valid text
    must be refused at its own line (every number of a valid BVH is checked)."""
    spans = [s for s in _tokens(data) if _is_number(data[s[0]:s[1]])]
    if not spans:
        return data, None
    a, b = rng.choice(spans)
    nonfinite = rng.random() < 0.3
    new = rng.choice(NONFINITE if nonfinite else ODD_NUMBERS).encode()
    return data[:a] + new + data[b:], _line_of(data, a) if nonfinite else None


def replace_frame_time(rng, data):
    """The Frame Time replaced: one outside 1e-4 .. 10 s (or not a number) must be
    refused at its line."""
    m = re.search(rb"(?im)^[ \t]*frame[ \t]+time:[ \t]*(\S+)", data)
    if m is None:
        return data, None
    new = rng.choice(NONFINITE + ODD_NUMBERS)
    a, b = m.span(1)
    inside = _is_number(new) and 1e-4 <= float(new) <= 10
    return data[:a] + new.encode() + data[b:], None if inside else _line_of(data, a)


def duplicate_name(rng, data):
    """A joint takes the name of another (or of one the renaming makes): still valid."""
    spans = [m.span(1) for m in re.finditer(rb"(?m)^[ \t]*(?:ROOT|JOINT)[ \t]+([^\r\n]+?)[ \t]*(?=[\r\n]|\Z)", data)]
    if len(spans) < 2:
        return data, None
    a, b = rng.choice(spans)
    c, d = rng.choice(spans)
    new = data[c:d] + rng.choice([b"", b"", b".001", b".002"])
    return data[:a] + new + data[b:], "read"


def truncate(rng, data):
    return data[:rng.randrange(len(data))], None


def _lines(data):
    return data.splitlines(keepends=True)


def duplicate_lines(rng, data):
    lines = _lines(data)
    i = rng.randrange(len(lines))
    k = rng.randint(1, 6)
    times = rng.choice([1, 2, 3, 50, 400])
    return b"".join(lines[:i + k] + lines[i:i + k] * times + lines[i + k:]), None


def delete_lines(rng, data):
    lines = _lines(data)
    i = rng.randrange(len(lines))
    return b"".join(lines[:i] + lines[i + rng.randint(1, 3):]), None


def swap_lines(rng, data):
    lines = _lines(data)
    if len(lines) < 2:
        return data, None
    i, j = rng.sample(range(len(lines)), 2)
    lines[i], lines[j] = lines[j], lines[i]
    return b"".join(lines), None


def line_ends(rng, data):
    text = re.sub(rb"\r\n|\r|\n", b"\n", data)
    return text.replace(b"\n", rng.choice([b"\r", b"\r\n", b"\n\n", b" \n", b"\x0c\n"])), None


MUTATIONS = [flip_bytes, insert_junk, swap_tokens, delete_token, replace_number, replace_number, replace_number,
             replace_frame_time, duplicate_name, truncate, duplicate_lines, delete_lines, swap_lines, line_ends]


def mutant(seed, index):
    """``(base name, mutant bytes, what must happen)``, always the same for the same
    ``seed`` and ``index``; see the mutations for what must happen."""
    rng = random.Random(seed * 1_000_003 + index)
    name, data = rng.choice(_BASES)
    n = rng.choice([1, 1, 1, 2, 3])
    expect = None
    for _ in range(n):
        if not data.strip():
            break
        data, expect = rng.choice(MUTATIONS)(rng, data)
    return name, data, expect if n == 1 else None


# --------------------------------------------------------------------------------------
# What every outcome must be
# --------------------------------------------------------------------------------------
def _file_lines(data):
    """Lines of ``data`` as the BVH rules count them (CR, LF, CRLF), decoded independently."""
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        try:
            data = data.decode("utf-16").encode("utf-8")
        except UnicodeDecodeError:
            return 1
    text = data.decode("latin-1")
    pieces = re.split(r"\r\n|\r|\n", text)
    return len(pieces) - (pieces[-1] == "")


def check(data, path, expect=None):
    """None if the reader handles ``data`` as it must, else what went wrong.

    ``expect``: None, "read" (the text is valid) or the line its BvhError must name.
    """
    import numpy as np

    from painanim import bvh

    try:
        ch = bvh.parse_channels(data, path=path, report=lambda kind, msg: None)
        m = ch.to_motion()
        pos, rot = m.forward_kinematics()
        ends = m.end_site_positions((pos, rot))
    except bvh.BvhError as err:
        n = _file_lines(data)
        if not (err.path == path and isinstance(err.line, int) and 1 <= err.line <= n + 1
                and str(err).startswith(f"{path}, line {err.line}: ") and "expected" in err.message):
            return f"BvhError without the file and a line of its {n}: {err}"
        if expect == "read":
            return f"BvhError for a valid text: {err}"
        if expect is not None and err.line != expect:
            return f"BvhError names line {err.line}, the bad number is on line {expect}: {err}"
        return None
    if expect not in (None, "read"):
        return f"read although line {expect} holds a number that must be refused"
    skel = ch.skeleton
    has_end = ~np.isnan(skel.end_sites).all(axis=1)
    arrays = [ch.values, skel.offsets, skel.end_sites[has_end], m.translations, m.rotations, pos, rot,
              ends[:, has_end]]
    if not all(np.isfinite(a).all() for a in arrays):
        return "read, with non-finite values in its arrays"
    if ch.values.ndim != 2 or len(ch.values) < 1 or ch.values.shape[1] != sum(map(len, skel.channel_layout)):
        return f"read, with channel values of shape {ch.values.shape}"
    if not (math.isfinite(ch.fps) and 0.1 <= ch.fps <= 1e4):
        return f"read, at {ch.fps} frames per second"
    if np.abs(skel.offsets).max() > 1e7:  # the bound the reader documents
        return "read, with an offset beyond the bound"
    return None


# --------------------------------------------------------------------------------------
# The child: a batch of mutants under limits
# --------------------------------------------------------------------------------------
class _Timeout(Exception):
    pass


def _on_alarm(signum, frame):
    raise _Timeout()


def run_batch(seed, start, count):
    """Check mutants ``start .. start+count-1`` of ``seed`` (in a child under limits);
    prints one JSON line per mutant started and per failure."""
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BYTES, MEMORY_BYTES))
    signal.signal(signal.SIGALRM, _on_alarm)
    for index in range(start, start + count):
        print(json.dumps({"start": index}), flush=True)
        name, data, expect = mutant(seed, index)
        signal.setitimer(signal.ITIMER_REAL, MUTANT_SECONDS)
        try:
            problem = check(data, f"mutant_{seed}_{index}.bvh", expect)
        except _Timeout:
            problem = f"took more than {MUTANT_SECONDS} s"
        except BaseException as exc:  # noqa: B036  (MemoryError, RecursionError, ...: all are failures)
            where = traceback.extract_tb(exc.__traceback__)[-4:]
            problem = ("".join(traceback.format_exception_only(exc)).strip()[-600:] + " at "
                       + " <- ".join(f"{Path(f.filename).name}:{f.lineno}" for f in where))
        finally:
            signal.setitimer(signal.ITIMER_REAL, 0)
        if problem:
            print(json.dumps({"seed": seed, "index": index, "base": name, "problem": problem}), flush=True)


def _run_child(seed, start, count):
    """Failures (dicts) of one batch run in a child process."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    cmd = [sys.executable, __file__, "--batch", str(seed), str(start), str(count)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=BATCH_SECONDS, env=env, cwd=REPO)
        out, err, rc = proc.stdout, proc.stderr, proc.returncode
    except subprocess.TimeoutExpired as exc:
        out = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        err, rc = f"batch took more than {BATCH_SECONDS} s", "timeout"
    records = [json.loads(s) for s in out.splitlines() if s.startswith("{")]
    failures = [r for r in records if "problem" in r]
    started = [r["start"] for r in records if "start" in r]
    if rc != 0 or len(started) != count:
        last = started[-1] if started else start
        failures.append({"seed": seed, "index": last, "problem": f"child ended ({rc}) while on this mutant: "
                                                                  f"{err.strip()[-600:]}"})
    return failures


BATCH = 375


def test_mutants_read_to_finite_arrays_or_raise_a_located_bvherror():
    failures = []
    for seed in SEEDS:
        for start in range(0, MUTANTS_PER_SEED, BATCH):
            failures += _run_child(seed, start, min(BATCH, MUTANTS_PER_SEED - start))
    report = "\n".join(f"seed {f['seed']} mutant {f['index']}: {f['problem']}  "
                       f"(python tests/test_bvh_fuzz.py {f['seed']} {f['index']})" for f in failures[:30])
    assert not failures, f"{len(failures)} mutants failed:\n{report}"


def test_the_mutants_are_the_same_every_run_and_hit_both_outcomes():
    # The same seed and index give the same bytes (the reproduce command relies on it),
    # and the mutants are neither all readable nor all refused.
    assert mutant(3, 17) == mutant(3, 17) and mutant(3, 17) != mutant(3, 18)
    from painanim import bvh

    outcomes = set()
    for index in range(60):
        _, data, _ = mutant(1, index)
        try:
            bvh.parse_channels(data, path="m.bvh", report=lambda kind, msg: None)
            outcomes.add("read")
        except bvh.BvhError:
            outcomes.add("refused")
    assert outcomes == {"read", "refused"}


def test_every_base_text_reads_without_a_warning():
    from painanim import bvh

    for name, data in _BASES:
        assert check(data, f"{name}.bvh") is None, name
        said = []
        ch = bvh.parse_channels(data, path=f"{name}.bvh", report=lambda kind, msg, said=said: said.append(msg))
        assert said == [] and ch.num_frames >= 2, (name, said)


_BASES = bases()

if __name__ == "__main__":
    if sys.argv[1] == "--batch":
        run_batch(*map(int, sys.argv[2:5]))
    else:
        seed, index = int(sys.argv[1]), int(sys.argv[2])
        name, data, expect = mutant(seed, index)
        if len(sys.argv) > 3:
            Path(sys.argv[3]).write_bytes(data)
        print(f"mutant {index} of seed {seed}, from {name}, {len(data)} bytes, must be "
              + {None: "read or refused", "read": "read"}.get(expect, f"refused at line {expect}"))
        print(check(data, f"mutant_{seed}_{index}.bvh", expect) or "handled as it must be")
