"""The stationary hurt loop: selective looping and a motion graph (paper §8).

After the impact the character has to stay in place for as long as the pain lasts
(``t_stationary``), without freezing and without a visible repetition.  The paper
(§8.1, §8.2; ``docs/algorithms.md`` section 5) loops a stationary part of the
recovery clip through a motion graph:

1. **Stationary frames** (§8.1): frames where the root-motion joint's ground-plane
   speed, measured over ~0.2 s, is below a threshold given in the motion's own units
   (by default 0.15 figure heights per second, so cm, CMU units and metres all work).
   :func:`longest_stationary_stretch` finds the default loop range: the longest run
   of such frames, optionally inside a search window.  Nothing assumes the character
   stands: a seated or lying stretch is found the same way.
2. **Selective looping** (§8.1): inside the loop range, non-stationary frames are
   trimmed; the first remaining posture is the reference; postures farther than
   ``delta`` from it are dropped.  Posture distance = sum over joints of the Euclidean
   distances between root-relative joint positions (:func:`posture_distance`).
3. **Motion graph** (§8.2, Kovar et al. 2002): nodes are the kept frames; edges are
   the natural successors ``i -> i+1`` and transitions ``i -> j+1`` wherever
   ``distance(i, j) < d_threshold``, except trivial ones (skips ahead of less than
   0.25 s, jumps back shorter than the walk's tabu window).  The default threshold is
   the smallest at which the back-jump cycles cover 60 % of the kept frames, capped
   at a mean of 4 % of the figure height per joint.  The graph is pruned to its
   largest strongly connected component (iterative Tarjan) so a walk never
   dead-ends.  Distances are computed in cache-sized blocks and only the pairs below
   the threshold are kept: no ``n x n x J`` array, not even an ``n x n`` matrix.
4. **Random walk** (:func:`random_walk`): seeded and reproducible; natural runs of
   0.25 s or more (0.75 s on average) joined by transitions, cheap ones preferred;
   never a jump onto a frame played within the tabu window (1.1 s), so no one-second
   window can repeat back to back; starts at the reference posture and ends at or
   near it (exact-length reachability plans the final approach), so it can hand over
   to the next stage.
5. **Synthesis** (:func:`synthesize_loop`): the walk's frames with a short blend at
   each transition (an offset from the frame the old run would have shown next,
   faded out by slerp on rotations and lerp on translations), and the root-motion
   joint's ground-plane position carried continuously across transitions and eased
   back onto the source, so the character neither slides nor jumps.

Beyond the paper: the heading can optionally be removed from the posture distance
(``remove_heading=True``); it is off by default because the loop plays every frame in
its own source orientation, so a heading difference is a real visual difference that a
transition would have to swing through.

Nothing here mutates its inputs.  Frame indices are source-frame indices of the input
Motion (0-based); ranges given as ``(first, last)`` are inclusive, ``(start, stop)``
search windows are half-open like Python slices.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from . import quat
from .motion import Motion

# Defaults, all relative to the figure so they hold in any unit.
STATIONARY_HEIGHTS_PER_SECOND = 0.15  # root ground speed below this is "stationary"
SMOOTH_SECONDS = 0.2                  # speed measured as displacement over this window
DELTA_HEIGHT_FRACTION = 0.10          # delta = 0.10 * figure height * joints (mean per joint)
COVERAGE = 0.6                        # d_threshold: back-jump cycles cover 60 % of the frames...
THRESHOLD_HEIGHT_FRACTION = 0.04      # ...capped at 0.04 * figure height * joints
MIN_GAP_SECONDS = 0.25                # transitions closer than this in the source are trivial
TABU_SECONDS = 1.1                    # no jump onto a frame played within this time
MIN_RUN_SECONDS = 0.25                # natural frames after a transition before the next
MEAN_RUN_SECONDS = 0.75               # average length of a natural run
END_TOLERANCE = 0.5                   # the walk may end this many d_threshold from its best end
END_LEVELS = (0.0, 0.25, 0.5, 1.0, np.inf)  # ...a growing fraction of it, as endings fail
BLEND_SECONDS = 0.1                   # transition blend length
ROOT_SETTLE_SECONDS = 1.0             # ground offset eased back onto the source over this
BLOCK_BYTES = 2 ** 20                  # one distance block (two are live): fits in cache


# -- stationary frames (§8.1) ---------------------------------------------------------------

def ground_speed(motion: Motion, smooth_seconds: float = SMOOTH_SECONDS, *, world=None) -> np.ndarray:
    """Ground-plane speed ``(F,)`` of the root-motion joint, in motion units per second.

    Measured as the ground-plane displacement over a window of ``smooth_seconds``
    centred on each frame (shortened at the clip ends), which is far less sensitive to
    mocap jitter than a frame-to-frame difference at 100-120 fps.  ``world`` may pass a
    precomputed ``motion.forward_kinematics()``.  Does not mutate ``motion``.
    """
    root = motion.root_positions(world)[:, list(motion.ground_axes)]
    F = len(root)
    if F < 2:
        return np.zeros(F)
    half = max(1, int(round(smooth_seconds * motion.fps / 2.0)))
    i = np.arange(F)
    a = np.clip(i - half, 0, F - 1)
    b = np.clip(i + half, 0, F - 1)
    return np.linalg.norm(root[b] - root[a], axis=-1) * motion.fps / (b - a)


def default_speed_threshold(motion: Motion) -> float:
    """0.15 figure heights per second, in the motion's own units per second."""
    return STATIONARY_HEIGHTS_PER_SECOND * motion.figure_height()


def stationary_frames(motion: Motion, speed_threshold: float = None, *,
                      smooth_seconds: float = SMOOTH_SECONDS, world=None) -> np.ndarray:
    """Bool mask ``(F,)``: frames where the root's ground-plane speed is below a threshold.

    ``speed_threshold`` is in motion units per second; by default
    :func:`default_speed_threshold` (0.15 figure heights per second: about 26 cm/s for a
    1.73 m figure, well under a slow step and well over mocap jitter).  The speed is
    :func:`ground_speed` (smoothed over ``smooth_seconds``); the up axis is read from
    the motion.  Does not mutate ``motion``.
    """
    if speed_threshold is None:
        speed_threshold = default_speed_threshold(motion)
    return ground_speed(motion, smooth_seconds, world=world) < speed_threshold


def runs(mask: np.ndarray) -> tuple:
    """Starts and (exclusive) stops of the True runs of a bool array."""
    m = np.concatenate(([False], np.asarray(mask, dtype=bool), [False]))
    d = np.diff(m.astype(np.int8))
    return np.nonzero(d == 1)[0], np.nonzero(d == -1)[0]


def longest_stationary_stretch(motion: Motion, min_seconds: float = 1.0, *, search=None,
                               search_seconds=None, speed_threshold: float = None,
                               smooth_seconds: float = SMOOTH_SECONDS, world=None) -> tuple:
    """``(first, last)``, inclusive frames of the longest run of stationary frames.

    This is how the default loop range is found.  ``search=(start, stop)`` limits the
    search to frames ``start .. stop-1`` (either may be None); ``search_seconds`` gives
    the same window in seconds (e.g. ``(20, None)`` for the boxing clip, whose hit is
    at ~20 s).  Runs are clipped to the window.  The earliest run wins a tie.  Raises
    ValueError when no run lasts ``min_seconds``.  Any posture qualifies (standing,
    seated, lying): only the root's ground-plane motion is measured.  Does not mutate
    ``motion``.
    """
    F = motion.num_frames
    if search is not None and search_seconds is not None:
        raise ValueError("give search (frames) or search_seconds, not both")
    if search_seconds is not None:
        s0, s1 = search_seconds
        search = (None if s0 is None else int(round(s0 * motion.fps)),
                  None if s1 is None else int(round(s1 * motion.fps)))
    start, stop = (0, F) if search is None else search
    start = 0 if start is None else max(0, int(start))
    stop = F if stop is None else min(F, int(stop))
    if stop <= start:
        raise ValueError(f"empty search window ({start}, {stop}) in a {F}-frame motion")
    mask = stationary_frames(motion, speed_threshold, smooth_seconds=smooth_seconds, world=world)
    starts, stops = runs(mask[start:stop])
    need = max(1, int(np.ceil(min_seconds * motion.fps)))
    if len(starts) == 0 or (stops - starts).max() < need:
        longest = 0 if len(starts) == 0 else int((stops - starts).max())
        raise ValueError(f"no stationary stretch of {min_seconds:g} s ({need} frames) in frames "
                         f"{start}..{stop - 1}; the longest is {longest} frames")
    k = int(np.argmax(stops - starts))
    return int(start + starts[k]), int(start + stops[k] - 1)


# -- posture distance (§8.1) ----------------------------------------------------------------

def body_joints(motion: Motion) -> list:
    """The joints that make up the figure: the root-motion joint and everything below it.

    A still joint above the hips (Bandai's ``joint_Root``) is not part of the posture.
    """
    return motion.skeleton.descendants(motion.hips_index())


def _heading_angles(motion: Motion, world_rot: np.ndarray) -> np.ndarray:
    """Heading ``(F,)`` of the pelvis about ``up``, up to one constant per motion.

    The pelvis frame carries the rest-pose vectors from the hips to the joints below
    them; the one that stays most horizontal over the clip (a hip joint, a shoulder)
    is projected on the ground plane, and its angle is measured counter-clockwise
    about ``up`` from the axis after ``up`` (X for Z up, Z for Y up).  Rest vectors,
    unlike the hips' local axes, turn with the figure when a motion is rotated
    (``space.transform``), so a turned copy of a motion gets the same headings plus
    the turn.
    """
    hip = motion.hips_index()
    rest = motion.skeleton.rest_positions()
    below = [j for j in body_joints(motion) if j != hip]
    vecs = rest[below] - rest[hip]
    length = np.linalg.norm(vecs, axis=-1)
    ok = length > 1e-6 * max(motion.figure_height(), 1e-300)
    u = motion.up_index
    if not ok.any():
        return np.zeros(len(world_rot))
    vecs = vecs[ok] / length[ok, None]
    w = quat.rotate(world_rot[:, hip, None, :], vecs[None])  # (F, K, 3)
    k = int(np.argmin(np.abs(w[..., u]).mean(axis=0)))
    a, b = (u + 1) % 3, (u + 2) % 3
    return np.arctan2(w[:, k, b], w[:, k, a])


def root_relative_positions(motion: Motion, *, remove_heading: bool = False, world=None) -> np.ndarray:
    """Root-relative body-joint positions ``(F, Jb, 3)`` for :func:`posture_distance`.

    World positions of the :func:`body_joints` minus the root-motion joint's position of
    the same frame (§4.1, §8.1).  With ``remove_heading`` (beyond the paper) each frame
    is also rotated about ``motion.up`` so the pelvis faces one common direction.
    ``world`` may pass a precomputed ``motion.forward_kinematics()``.  Does not mutate
    ``motion``.
    """
    pos, rot = world if world is not None else motion.forward_kinematics()
    hip = motion.hips_index()
    rel = (pos - pos[:, hip:hip + 1])[:, body_joints(motion)]
    if remove_heading:
        theta = _heading_angles(motion, rot)
        q = quat.from_axis_angle(motion.up_vector, -theta)
        rel = quat.rotate(q[:, None, :], rel)
    return rel


def posture_distance(a, b) -> np.ndarray:
    """§8.1: sum over joints of the Euclidean distances between corresponding joints.

    ``a`` and ``b`` are root-relative positions ``(..., J, 3)`` (see
    :func:`root_relative_positions`), broadcast against each other; the result has
    their leading shape, in the motion's units.  Does not mutate its inputs.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    return np.linalg.norm(a - b, axis=-1).sum(axis=-1)


# -- blockwise distances --------------------------------------------------------------------

def _augmented(P: np.ndarray) -> tuple:
    """Per-joint factors so one matmul gives squared distances: ``A[j] @ B[j]``.

    ``[a, |a|^2, 1] . [-2b, 1, |b|^2] = |a - b|^2``; a matmul with inner size 5 per
    joint replaces a ``(rows, cols, 3)`` difference array.
    """
    n, J, _ = P.shape
    sq = np.einsum("njk,njk->nj", P, P)
    ones = np.ones((n, J, 1))
    A = np.ascontiguousarray(np.concatenate((P, sq[..., None], ones), axis=-1).transpose(1, 0, 2))
    B = np.ascontiguousarray(np.concatenate((-2.0 * P, ones, sq[..., None]), axis=-1).transpose(1, 2, 0))
    return A, B


def _distance_block(A, B, rows, c0: int, c1: int, out: np.ndarray, tmp: np.ndarray) -> np.ndarray:
    """Posture distances between frames ``rows`` and ``c0 .. c1-1``, into ``out``."""
    for j in range(A.shape[0]):
        np.matmul(A[j, rows], B[j, :, c0:c1], out=tmp)
        np.maximum(tmp, 0.0, out=tmp)  # rounding can make a zero distance slightly negative
        if j == 0:
            np.sqrt(tmp, out=out)
        else:
            np.sqrt(tmp, out=tmp)
            out += tmp
    return out


def _block_rows(n: int, block_bytes: int) -> int:
    return int(max(1, min(n, block_bytes // (8 * max(n, 1)))))


def transition_candidates(positions: np.ndarray, threshold: float, *,
                          block_bytes: int = BLOCK_BYTES) -> tuple:
    """All pairs ``a < b`` with posture distance below ``threshold``, blockwise.

    ``positions`` are root-relative ``(n, J, 3)``.  Returns ``(a, b, d)`` sorted by
    ``(a, b)``.  Rows are processed in blocks of about ``block_bytes`` per array (two
    arrays of ``rows x n`` floats are live), so memory stays far below ``n x n``, let
    alone ``n x n x J``; only the candidates are kept.  Does not mutate its inputs.
    """
    P = np.asarray(positions, dtype=float)
    n = len(P)
    # Centring each joint changes no distance but shrinks |a|^2 + |b|^2 - 2 a.b's
    # cancellation error on near-equal postures.
    A, B = _augmented(P - P.mean(axis=0) if n else P)
    per = _block_rows(n, block_bytes)
    ia, ib, dd = [], [], []
    for r0 in range(0, n - 1, per):
        r1 = min(n - 1, r0 + per)
        c0 = r0 + 1
        out = np.empty((r1 - r0, n - c0))
        tmp = np.empty_like(out)
        _distance_block(A, B, slice(r0, r1), c0, n, out, tmp)
        # Only the strict upper triangle: column c0 + k belongs to row r0 + i when k >= i.
        below = out < threshold
        below &= np.arange(n - c0)[None, :] >= np.arange(r1 - r0)[:, None]
        i, k = np.nonzero(below)
        ia.append(i + r0)
        ib.append(k + c0)
        dd.append(out[i, k])
    if not ia:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    return (np.concatenate(ia).astype(np.int64), np.concatenate(ib).astype(np.int64),
            np.concatenate(dd))


def _lookup(keys: np.ndarray, values: np.ndarray, x: np.ndarray, y: np.ndarray, n: int) -> np.ndarray:
    """Entries ``(x, y)`` of the symmetric distance matrix known only by its candidates.

    0 on the diagonal, +inf outside the matrix or where the pair is not a candidate (it
    is then at or above the threshold, hence above every candidate).
    """
    lo, hi = np.minimum(x, y), np.maximum(x, y)
    if len(keys) == 0:
        return np.where(lo == hi, 0.0, np.inf)
    inside = (lo >= 0) & (hi < n)
    k = lo * n + hi
    pos = np.clip(np.searchsorted(keys, k), 0, len(keys) - 1)
    found = inside & (keys[pos] == k) & (lo != hi)
    return np.where(lo == hi, 0.0, np.where(found, values[pos], np.inf))


def _row_minima(a: np.ndarray, b: np.ndarray, d: np.ndarray, n: int) -> tuple:
    """Which candidate pairs are local minima along their row, for both directions.

    Pair ``(a, b)`` stands for the transition from ``a`` (row ``a``, compared with
    ``b - 1`` and ``b + 1``) and for the one from ``b`` (row ``b``, compared with
    ``a - 1`` and ``a + 1``).  Entries next to the diagonal compare with its 0, so the
    slope of the trivial near-diagonal band never counts as a minimum.
    """
    keys = a * n + b  # sorted: candidates come row-major
    from_a = (d <= _lookup(keys, d, a, b - 1, n)) & (d <= _lookup(keys, d, a, b + 1, n))
    from_b = (d <= _lookup(keys, d, a - 1, b, n)) & (d <= _lookup(keys, d, a + 1, b, n))
    return from_a, from_b


def _matrix_minima(a: np.ndarray, b: np.ndarray, d: np.ndarray, n: int) -> np.ndarray:
    """Which candidate pairs are local minima of the matrix in their 3 x 3 neighbourhood."""
    keys = a * n + b
    keep = np.ones(len(a), dtype=bool)
    for da in (-1, 0, 1):
        for db in (-1, 0, 1):
            if da or db:
                keep &= d <= _lookup(keys, d, a + da, b + db, n)
    return keep


# -- strongly connected components ----------------------------------------------------------

def strongly_connected_components(num_nodes: int, src, dst) -> np.ndarray:
    """Component label per node of the directed graph ``src[e] -> dst[e]`` (Tarjan).

    Iterative (no recursion limit), O(nodes + edges).  Labels are 0.. in the order
    Tarjan completes the components.  Does not mutate its inputs.
    """
    src = np.asarray(src, dtype=np.int64)
    dst = np.asarray(dst, dtype=np.int64)
    order = np.argsort(src, kind="stable")
    targets = dst[order].tolist()
    indptr = np.searchsorted(src[order], np.arange(num_nodes + 1)).tolist()
    index = [-1] * num_nodes
    low = [0] * num_nodes
    on_stack = [False] * num_nodes
    label = [-1] * num_nodes
    stack = []
    counter = 0
    ncomp = 0
    for root in range(num_nodes):
        if index[root] >= 0:
            continue
        work = [(root, indptr[root])]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack[root] = True
        while work:
            v, e = work[-1]
            end = indptr[v + 1]
            descended = False
            while e < end:
                w = targets[e]
                e += 1
                if index[w] < 0:
                    work[-1] = (v, e)
                    index[w] = low[w] = counter
                    counter += 1
                    stack.append(w)
                    on_stack[w] = True
                    work.append((w, indptr[w]))
                    descended = True
                    break
                if on_stack[w] and index[w] < low[v]:
                    low[v] = index[w]
            if descended:
                continue
            work.pop()
            if work:
                u = work[-1][0]
                if low[v] < low[u]:
                    low[u] = low[v]
            if low[v] == index[v]:
                while True:
                    w = stack.pop()
                    on_stack[w] = False
                    label[w] = ncomp
                    if w == v:
                        break
                ncomp += 1
    return np.asarray(label, dtype=np.int64)


# -- selective looping (§8.1) -----------------------------------------------------------------

@dataclass
class LoopSelection:
    """What §8.1 keeps of a loop range.

    frames        kept source frames, sorted ``(K,)``
    reference     the reference frame (first stationary frame of the range)
    delta         the posture-distance limit used, motion units
    distances     posture distance of each kept frame to the reference ``(K,)``
    stationary    number of stationary frames in the range before the delta cut
    speed_threshold  the ground-speed threshold used, motion units per second
    """

    frames: np.ndarray
    reference: int
    delta: float
    distances: np.ndarray
    stationary: int
    speed_threshold: float


def default_delta(motion: Motion) -> float:
    """``0.10 * figure_height * body joints``: postures whose joints sit on average more
    than a tenth of the figure's height from the reference are another posture.

    Chosen on the real clips: it keeps all of the CMU and Bandai standing stretches and
    cuts the boxer's seated stretch where he starts gathering himself to get up
    (~27.3 s of 24.5-27.8 s).
    """
    return DELTA_HEIGHT_FRACTION * motion.figure_height() * len(body_joints(motion))


def selective_loop(motion: Motion, first: int, last: int, delta: float = None, *,
                   speed_threshold: float = None, smooth_seconds: float = SMOOTH_SECONDS,
                   remove_heading: bool = False, world=None, positions=None) -> LoopSelection:
    """§8.1 on frames ``first .. last`` (inclusive): trim, pick the reference, cut at delta.

    Non-stationary frames (:func:`stationary_frames`) are dropped, the first remaining
    one is the reference, and frames whose :func:`posture_distance` to it exceeds
    ``delta`` (default :func:`default_delta`) are dropped.  ``positions`` may pass
    :func:`root_relative_positions` of the whole motion.  Does not mutate ``motion``.
    """
    F = motion.num_frames
    first, last = int(first), int(last)
    if not 0 <= first <= last < F:
        raise ValueError(f"loop range ({first}, {last}) outside the motion's {F} frames")
    world = world if world is not None else motion.forward_kinematics()
    if speed_threshold is None:
        speed_threshold = default_speed_threshold(motion)
    mask = stationary_frames(motion, speed_threshold, smooth_seconds=smooth_seconds, world=world)
    cand = first + np.nonzero(mask[first:last + 1])[0]
    if len(cand) == 0:
        raise ValueError(f"no stationary frame in {first}..{last}")
    if positions is None:
        positions = root_relative_positions(motion, remove_heading=remove_heading, world=world)
    ref = int(cand[0])
    dist = posture_distance(positions[cand], positions[ref])
    if delta is None:
        delta = default_delta(motion)
    keep = dist <= delta
    return LoopSelection(frames=cand[keep].astype(np.int64), reference=ref, delta=float(delta),
                         distances=dist[keep], stationary=int(len(cand)),
                         speed_threshold=float(speed_threshold))


# -- the motion graph (§8.2) --------------------------------------------------------------------

@dataclass
class MotionGraph:
    """A motion graph over source frames, pruned to its largest strongly connected component.

    frames        source frame of each node, sorted ``(N,)``
    indptr, targets, costs, transition
                  CSR out-edges: node ``v``'s edges are ``indptr[v] .. indptr[v+1]-1``,
                  going to node ``targets[e]``; ``costs[e]`` is the posture distance the
                  transition was accepted with (0 for natural successors);
                  ``transition[e]`` is False for natural successors
    positions     root-relative positions of the nodes ``(N, J, 3)``
    reference_posture  root-relative positions of the reference frame ``(J, 3)``
    fps           frames per second of the source
    reference_frame  the §8.1 reference frame
    lead_in       source frames from the reference to the entry node (excluded), empty
                  when the reference is a node; see ``entry``
    entry         node where a walk enters the graph
    d_threshold, min_gap, min_back  the transition rule used (distance; shortest skip
                  ahead and jump back, in frames)
    kept_frames   number of frames the graph was built from (before pruning)
    candidates    number of transition edges before pruning
    seconds       timings of the build steps
    """

    frames: np.ndarray
    indptr: np.ndarray
    targets: np.ndarray
    costs: np.ndarray
    transition: np.ndarray
    positions: np.ndarray
    fps: float
    reference_frame: int
    reference_posture: np.ndarray
    lead_in: np.ndarray
    entry: int
    d_threshold: float
    min_gap: int
    min_back: int
    kept_frames: int
    candidates: int
    seconds: dict = field(default_factory=dict)

    @property
    def num_nodes(self) -> int:
        return len(self.frames)

    @property
    def num_edges(self) -> int:
        return len(self.targets)

    @property
    def num_transitions(self) -> int:
        return int(self.transition.sum())

    @property
    def sources(self) -> np.ndarray:
        """Source node of each edge ``(E,)``."""
        return np.repeat(np.arange(self.num_nodes), np.diff(self.indptr))

    def node_of(self, frame: int) -> int:
        """Node index of a source frame (KeyError if it is not a node)."""
        k = int(np.searchsorted(self.frames, frame))
        if k < len(self.frames) and self.frames[k] == frame:
            return k
        raise KeyError(f"frame {frame} is not a node of the graph")

    def edge_cost(self, frame_from: int, frame_to: int) -> float:
        """Cost of the edge between two source frames (KeyError if there is none)."""
        u, v = self.node_of(frame_from), self.node_of(frame_to)
        sl = slice(self.indptr[u], self.indptr[u + 1])
        hit = np.nonzero(self.targets[sl] == v)[0]
        if len(hit) == 0:
            raise KeyError(f"no edge {frame_from} -> {frame_to}")
        return float(self.costs[sl][hit[0]])

    def is_strongly_connected(self) -> bool:
        labels = strongly_connected_components(self.num_nodes, self.sources, self.targets)
        return self.num_nodes > 0 and bool(np.all(labels == labels[0]))


def default_min_gap(fps: float) -> int:
    """Transitions between frames closer than 0.25 s would only stutter or skip a little."""
    return max(2, int(round(MIN_GAP_SECONDS * fps)))


def threshold_cap(motion: Motion) -> float:
    """Largest default ``d_threshold``: ``0.04 * figure_height * body joints``.

    A mean of 4 % of the height per joint (~7 cm for a 1.73 m figure): beyond that the
    short blend of a transition would be seen as a movement of its own.
    """
    return THRESHOLD_HEIGHT_FRACTION * motion.figure_height() * len(body_joints(motion))


def _cycle_coverage(lo: np.ndarray, hi: np.ndarray) -> int:
    """Nodes of the largest group of overlapping intervals ``[lo, hi]`` (sorted by ``lo``).

    Each interval is a cycle (a back-jump from ``hi`` to ``lo`` plus the natural run
    between them); cycles that share a node are strongly connected together.
    """
    if len(lo) == 0:
        return 0
    reach = np.maximum.accumulate(hi)
    new = np.concatenate(([True], lo[1:] > reach[:-1]))
    starts = np.nonzero(new)[0]
    return int((np.maximum.reduceat(hi, starts) - lo[starts] + 1).max())


def coverage_threshold(src_node, dst_node, cost, run_id, num_nodes: int, *,
                       coverage: float = COVERAGE, cap: float = np.inf) -> float:
    """Smallest threshold whose back-jump cycles cover ``coverage`` of the nodes.

    ``src_node -> dst_node`` are candidate transitions (node indices of sorted frames)
    with their costs; backward ones (``dst <= src``) inside one natural run
    (``run_id``) close cycles.  The coverage of a threshold is the size of the largest
    group of overlapping cycles using only transitions cheaper than it, a lower bound on
    the largest strongly connected component.  Returns the midpoint between the cost
    that first reaches the coverage and the next one (so "< threshold" accepts exactly
    the transitions that count), or ``cap`` when none does.  Monotone in the
    threshold, so a bisection over the sorted costs finds it.
    """
    src_node, dst_node, cost = (np.asarray(x) for x in (src_node, dst_node, cost))
    back = (dst_node <= src_node) & (run_id[dst_node] == run_id[src_node])
    lo, hi, c = dst_node[back], src_node[back], cost[back]
    order = np.argsort(lo, kind="stable")
    lo, hi, c = lo[order], hi[order], c[order]
    levels = np.unique(c)
    need = coverage * num_nodes
    if len(levels) == 0 or _cycle_coverage(lo, hi) < need:
        return float(cap)
    a, b = 0, len(levels) - 1  # levels[b] reaches the coverage
    while a < b:
        m = (a + b) // 2
        keep = c <= levels[m]
        if _cycle_coverage(lo[keep], hi[keep]) >= need:
            b = m
        else:
            a = m + 1
    nxt = levels[b + 1] if b + 1 < len(levels) else cap
    if not np.isfinite(nxt):
        return float(np.nextafter(levels[b], np.inf))
    return float(0.5 * (levels[b] + nxt))


def _csr(num_nodes: int, src, dst, cost, is_tr) -> tuple:
    order = np.lexsort((dst, src))
    src, dst, cost, is_tr = src[order], dst[order], cost[order], is_tr[order]
    indptr = np.searchsorted(src, np.arange(num_nodes + 1)).astype(np.int64)
    return indptr, dst, cost, is_tr


def default_min_back(fps: float) -> int:
    """Shortest backward transition: one frame more than the default tabu window.

    A jump back by fewer frames lands on a frame played within the tabu window whenever
    the walk arrived by a natural run, so it could never be taken; kept in the graph,
    such jumps only lead into traps (regions left by tabu jumps alone).
    """
    return int(round(TABU_SECONDS * fps)) + 1


def build_graph(motion: Motion, frames, d_threshold: float = None, *, reference: int = None,
                min_gap: int = None, min_back: int = None, minima: str = None,
                coverage: float = COVERAGE, remove_heading: bool = False,
                block_bytes: int = BLOCK_BYTES, world=None, positions=None) -> MotionGraph:
    """§8.2: the motion graph over source ``frames`` (the frames §8.1 kept).

    Edges: ``i -> i+1`` when both are kept, and transitions ``i -> j+1`` (``i`` and
    ``j+1`` kept; ``j`` may be any frame of the clip, so a run's first frame can be
    entered too) wherever ``posture_distance(i, j) < d_threshold``, except trivial
    ones: forward skips need ``j - i >= min_gap`` (default :func:`default_min_gap`),
    backward jumps ``i - (j+1) >= min_back`` (default :func:`default_min_back`, in step
    with the walk's tabu window).

    ``d_threshold`` defaults to the smallest value at which the back-jump cycles cover
    ``coverage`` (60 %) of the kept frames (:func:`coverage_threshold`), capped at
    :func:`threshold_cap`.  A stationary stretch drifts rather than repeats, so a
    percentile of all pair distances says little about whether the graph will loop;
    coverage says exactly that.

    ``minima`` thins the transitions to local minima of the distance matrix:
    ``"matrix"`` (3 x 3 neighbourhood, Kovar et al. 2002) or ``"row"`` (the best ``j``
    of each valley of row ``i``).  The default, ``None``, keeps every pair under the
    threshold: on a drifting stretch the matrix has almost no minima off the diagonal
    (the boxer's seated stretch keeps 8, all trivial), and :func:`random_walk` sets the
    jump rate itself, so more candidate transitions only mean more variety.

    The graph is pruned to its largest strongly connected component; a walk enters it
    from ``reference`` (default: the first frame) along the shortest path of the
    unpruned graph, or, if there is none, at the node nearest in posture.  Distances
    are computed blockwise (:func:`transition_candidates`).  Does not mutate ``motion``.
    """
    t0 = time.perf_counter()
    seconds = {}
    frames = np.unique(np.asarray(frames, dtype=np.int64))
    if len(frames) < 2:
        raise ValueError("a motion graph needs at least 2 frames")
    if frames[0] < 0 or frames[-1] >= motion.num_frames:
        raise ValueError("frames outside the motion")
    reference = int(frames[0]) if reference is None else int(reference)
    if positions is None:
        positions = root_relative_positions(motion, remove_heading=remove_heading, world=world)
    min_gap = default_min_gap(motion.fps) if min_gap is None else int(min_gap)
    min_back = default_min_back(motion.fps) if min_back is None else int(min_back)
    # Compared frames: the kept ones and the frame before each, the "j" of i -> j+1.
    prev = frames - 1
    U = np.union1d(frames, prev[prev >= 0])
    PU = positions[U]
    N0 = len(frames)
    seconds["prepare"] = time.perf_counter() - t0

    t = time.perf_counter()
    limit = threshold_cap(motion) if d_threshold is None else float(d_threshold)
    a, b, d = transition_candidates(PU, limit, block_bytes=block_bytes)
    seconds["distances"] = time.perf_counter() - t

    t = time.perf_counter()
    # Each symmetric pair (a, b) stands for two transitions: U[a] -> U[b]+1 and U[b] -> U[a]+1.
    if minima == "row":
        from_a, from_b = _row_minima(a, b, d, len(U))
    elif minima == "matrix":
        from_a = from_b = _matrix_minima(a, b, d, len(U))
    elif minima is None:
        from_a = from_b = np.ones(len(a), bool)
    else:
        raise ValueError(f"minima must be 'row', 'matrix' or None, got {minima!r}")
    is_node = np.isin(U, frames)
    nxt_node = np.isin(U + 1, frames)
    fwd = from_a & is_node[a] & nxt_node[b]
    bwd = from_b & is_node[b] & nxt_node[a]
    fr_src = np.concatenate((U[a[fwd]], U[b[bwd]]))
    fr_dst = np.concatenate((U[b[fwd]] + 1, U[a[bwd]] + 1))
    tr_cost = np.concatenate((d[fwd], d[bwd]))
    step = fr_dst - fr_src  # the natural step would be +1
    useful = (step - 1 >= min_gap) | (-step >= min_back)
    fr_src, fr_dst, tr_cost = fr_src[useful], fr_dst[useful], tr_cost[useful]
    tr_src = np.searchsorted(frames, fr_src)
    tr_dst = np.searchsorted(frames, fr_dst)
    nat = np.nonzero(np.diff(frames) == 1)[0]
    if d_threshold is None:
        run_id = np.concatenate(([0], np.cumsum(np.diff(frames) != 1)))
        d_threshold = coverage_threshold(tr_src, tr_dst, tr_cost, run_id, N0, coverage=coverage, cap=limit)
        ok = tr_cost < d_threshold
        tr_src, tr_dst, tr_cost = tr_src[ok], tr_dst[ok], tr_cost[ok]
    d_threshold = float(d_threshold)
    seconds["threshold"] = time.perf_counter() - t

    t = time.perf_counter()
    num_candidates = len(tr_src)
    src = np.concatenate((nat, tr_src))
    dst = np.concatenate((nat + 1, tr_dst))
    cost = np.concatenate((np.zeros(len(nat)), tr_cost))
    is_tr = np.concatenate((np.zeros(len(nat), bool), np.ones(num_candidates, bool)))

    labels = strongly_connected_components(N0, src, dst)
    sizes = np.bincount(labels)
    # Largest component; a tie goes to the one holding the earliest frame.
    big = int(labels[np.nonzero(sizes[labels] == sizes.max())[0][0]])
    inside = labels == big
    if sizes[big] < 2:
        raise ValueError(f"the motion graph has no cycle (d_threshold={d_threshold:g} too small?)")

    # Lead-in: shortest path in the unpruned graph from the reference into the component.
    lead_in = np.zeros(0, np.int64)
    entry_old = None
    r = int(np.searchsorted(frames, reference))
    if r < N0 and frames[r] == reference:
        if inside[r]:
            entry_old = r
        else:
            indptr0, targets0, _, _ = _csr(N0, src, dst, cost, is_tr)
            parent = np.full(N0, -1)
            parent[r] = r
            queue = [r]
            while queue and entry_old is None:
                nq = []
                for v in queue:
                    for w in targets0[indptr0[v]:indptr0[v + 1]].tolist():
                        if parent[w] < 0:
                            parent[w] = v
                            if inside[w]:
                                entry_old = w
                                break
                            nq.append(w)
                    if entry_old is not None:
                        break
                queue = nq
            if entry_old is not None:
                path = []
                v = parent[entry_old]
                while True:
                    path.append(int(frames[v]))
                    if v == r:
                        break
                    v = parent[v]
                lead_in = np.asarray(path[::-1], dtype=np.int64)
    keep_nodes = np.nonzero(inside)[0]
    if entry_old is None:
        dist_ref = posture_distance(positions[frames[keep_nodes]], positions[reference])
        entry_old = int(keep_nodes[np.argmin(dist_ref)])
    new_index = np.full(N0, -1)
    new_index[keep_nodes] = np.arange(len(keep_nodes))
    e_ok = inside[src] & inside[dst]
    indptr, targets, costs, transition = _csr(len(keep_nodes), new_index[src[e_ok]], new_index[dst[e_ok]],
                                              cost[e_ok], is_tr[e_ok])
    seconds["graph"] = time.perf_counter() - t
    seconds["total"] = time.perf_counter() - t0
    kept = frames[keep_nodes]
    return MotionGraph(frames=kept, indptr=indptr, targets=targets, costs=costs, transition=transition,
                       positions=positions[kept].copy(), fps=motion.fps, reference_frame=reference,
                       reference_posture=positions[reference].copy(),
                       lead_in=lead_in, entry=int(new_index[entry_old]), d_threshold=d_threshold,
                       min_gap=min_gap, min_back=min_back, kept_frames=N0, candidates=int(num_candidates),
                       seconds=seconds)


# -- random walk ------------------------------------------------------------------------------

def _plan_horizon(num_steps: int, num_nodes: int) -> int:
    # Exact-length reachability needs (horizon x nodes) booleans; a few times the node
    # count ahead every node reaches every other in practice, so planning further ahead
    # adds nothing but memory.
    return int(min(num_steps, max(64, 4 * num_nodes), max(64, 20_000_000 // max(num_nodes, 1))))


class _Walker:
    """State of one random walk: the graph's arrays, tabu bookkeeping, lookahead."""

    def __init__(self, graph: MotionGraph, tabu: int, lookahead: int):
        self.g = graph
        self.tabu = tabu
        self.lookahead = lookahead
        self.N = graph.num_nodes
        src = graph.sources
        self.src = src
        nat = ~graph.transition
        self.nat_next = np.full(self.N, -1)
        self.nat_next[src[nat]] = graph.targets[nat]
        # run_end[v]: last node of v's natural run (natural successors are v+1, v+2, ...).
        run_end = np.arange(self.N)
        for v in range(self.N - 2, -1, -1):
            if self.nat_next[v] == v + 1:
                run_end[v] = run_end[v + 1]
        self.run_end = run_end
        self.last_visit = np.full(self.N, -10 ** 9, dtype=np.int64)

    def free(self, edges: np.ndarray, t: int) -> np.ndarray:
        """Transition edges whose target was not played within the tabu window."""
        return edges[t - self.last_visit[self.g.targets[edges]] > self.tabu]

    def escapes(self, v: int, t: int, steps_left: int) -> bool:
        """Whether a walk at node ``v`` at time ``t`` can leave its natural run by a free
        transition, if it plays the run on naturally, or ends within it (``steps_left``
        more frames).  Looks ``lookahead`` nodes ahead; farther than that, the run itself
        ages every target out of the tabu window."""
        end = self.run_end[v]
        if end - v > self.lookahead or end - v >= steps_left:
            return True
        g = self.g
        lo, hi = g.indptr[v], g.indptr[end + 1]
        tr = np.nonzero(g.transition[lo:hi])[0] + lo
        if len(tr) == 0:
            return False
        s = self.src[tr]
        w = g.targets[tr]
        # A skip ahead within the same run only brings the same dead end nearer.
        leaves = (w < v) | (w > end)
        s, w = s[leaves], w[leaves]
        t_s = t + (s - v)
        on_run = (w >= v) & (w <= s)  # played on the way, at its predicted time
        lv = np.where(on_run, t + (w - v), self.last_visit[w])
        return bool(np.any(t_s - lv > self.tabu))


def random_walk(graph: MotionGraph, num_frames: int, seed=0, *, tabu_seconds: float = TABU_SECONDS,
                min_run_seconds: float = MIN_RUN_SECONDS, mean_run_seconds: float = MEAN_RUN_SECONDS,
                end_frame: int = None, end_posture=None, end_run: int = None,
                end_tolerance: float = None, max_backtracks: int = None, return_info: bool = False):
    """A seeded random walk of exactly ``num_frames`` source frames through ``graph``.

    Start: the reference frame (through ``graph.lead_in`` when the reference is not
    itself a node).  End: the node nearest in posture to ``end_frame`` (a node's frame),
    to ``end_posture`` (root-relative positions ``(J, 3)``) or by default to the
    reference posture, among those the walk can reach in exactly the steps left and
    arrive at by a natural run of ``end_run`` frames (default 0.1 s, the blend length),
    so the last frame shows that posture itself, not a blend.  The final approach is
    planned by forward and backward reachability of exact length over the last
    ``_plan_horizon`` steps.  When no such ending keeps the tabu, ends a little
    farther from the best reachable one are accepted: a quarter, a half, all of
    ``end_tolerance`` (default half of ``d_threshold``) farther, and as a last resort
    any end (only walks too short to come back in time get there).

    Runs: after a transition the walk follows natural successors for at least
    ``min_run_seconds``, then leaves with a constant chance per frame so that runs
    last ``mean_run_seconds`` on average.  Transitions are drawn with weight
    ``exp(-3 cost / d_threshold)``, so cheap ones are preferred.  Tabu: a transition
    is never taken while its target frame was played within ``tabu_seconds`` (which
    also covers reusing a recent transition).  A back-to-back repetition of a window of
    W frames needs a jump onto a frame played W frames earlier, so with
    ``tabu_seconds >= W`` none can happen.  A lookahead avoids choices whose natural
    run ahead has no free way out; when the tabu still leaves no way out, the walk
    rolls back (one tabu window, then twice as far for each failure in a row) and walks
    again with fresh draws.  Only after ``max_backtracks`` roll-backs in a row (default
    12), or ``max(4 max_backtracks, num_frames / 8)`` in all, does it take the least
    recent tabu jump, counted as ``tabu_violations`` in the info.

    ``seed`` goes to ``numpy.random.default_rng``: the same graph, length and seed give
    the same frames.  Returns the frames ``(num_frames,)`` int64, or ``(frames, info)``
    with ``return_info``.  Does not mutate ``graph``.
    """
    num_frames = int(num_frames)
    if num_frames < 1:
        raise ValueError("num_frames must be at least 1")
    rng = np.random.default_rng(seed)
    g = graph
    N = g.num_nodes
    targets, is_tr = g.targets, g.transition
    fps = g.fps
    tabu = int(round(tabu_seconds * fps))
    min_run = int(round(min_run_seconds * fps))
    p_jump = 1.0 / max(1.0, (mean_run_seconds - min_run_seconds) * fps)
    end_run = max(2, int(round(BLEND_SECONDS * fps))) if end_run is None else max(0, int(end_run))
    budget = 12 if max_backtracks is None else int(max_backtracks)
    total_budget = max(4 * budget, num_frames // 8)
    end_tolerance = END_TOLERANCE * g.d_threshold if end_tolerance is None else float(end_tolerance)
    weights_all = np.exp(-3.0 * g.costs / max(g.d_threshold, 1e-300))
    info = {"tabu_violations": 0, "backtracks": 0, "planned_steps": 0}
    out = [int(f) for f in g.lead_in[:num_frames]]
    if len(out) == num_frames:
        frames = np.asarray(out, dtype=np.int64)
        return (frames, info) if return_info else frames

    if end_posture is not None:
        end_pos = np.asarray(end_posture, dtype=float)
    elif end_frame is None:
        end_pos = g.reference_posture
    else:
        try:
            end_pos = g.positions[g.node_of(int(end_frame))]
        except KeyError:
            raise ValueError(f"end_frame {end_frame} is not a node of the graph; pass its posture "
                             "as end_posture") from None
    end_dist = posture_distance(g.positions, end_pos)

    walker = _Walker(g, tabu, lookahead=2 * tabu + 2)
    src_of = walker.src
    last_visit = walker.last_visit
    base = len(out)
    nodes = []      # node of every walked frame from ``base`` on
    undo = []       # previous last_visit of that node, to roll back
    runs = []       # frames since the last transition, at each walked frame
    plan = None     # (made at t, tail, back): back[m] = nodes reaching the pre-end node in m steps

    def make_plan(cur, rem):
        reach = [np.zeros(N, bool)]
        reach[0][cur] = True
        for _ in range(rem):
            if len(reach) > 1 and reach[-1] is reach[-2]:
                reach.append(reach[-1])     # a fixed point: every later step is the same set
                continue
            nxt = np.zeros(N, bool)
            nxt[targets[reach[-1][src_of]]] = True
            reach.append(reach[-1] if np.array_equal(nxt, reach[-1]) else nxt)
        # The longest natural tail (up to end_run) some reachable end allows.
        for tail in range(min(end_run, rem), -1, -1):
            pre = np.nonzero(reach[rem - tail] & (walker.run_end - np.arange(N) >= tail))[0]
            if len(pre):
                break
        # Any end within end_tolerance of the best reachable one will do: the freedom
        # lets the walk keep its tabu and run lengths on the final approach.
        d_pre = end_dist[pre + tail]
        best = d_pre.min()
        back = np.zeros((rem - tail + 1, N), bool)
        slack = np.inf if np.isinf(END_LEVELS[level]) else end_tolerance * END_LEVELS[level]
        back[0, pre[d_pre <= best + slack]] = True
        for m in range(1, rem - tail + 1):
            if m > 1 and np.array_equal(back[m - 1], back[m - 2]):
                back[m:] = back[m - 1]      # a fixed point: the rest are the same set
                break
            back[m, src_of[back[m - 1][targets]]] = True
        info["planned_steps"] = rem
        info["best_end_distance"] = float(best)
        info["end_tolerance"] = slack
        return tail, back

    def allowed(cur, rem):
        edges = np.arange(g.indptr[cur], g.indptr[cur + 1])
        if plan is not None:
            _, tail, back = plan
            if rem <= tail:
                return edges[~is_tr[edges]]
            return edges[back[rem - tail - 1][targets[edges]]]
        return edges

    def choose(cur, t, rem, since_jump):
        """The next edge, or None when every way out is tabu."""
        edges = allowed(cur, rem)
        natural = edges[~is_tr[edges]]
        free = walker.free(edges[is_tr[edges]], t)
        nat_ok = len(natural) > 0 and walker.escapes(int(targets[natural[0]]), t, rem - 1)
        if len(natural) and (not len(free) or (nat_ok and (since_jump < min_run or rng.random() >= p_jump))):
            return int(natural[0])
        if len(free) == 0:
            return None
        if len(free) > 1:
            # Weighted random order (Efraimidis-Spirakis keys), tried until one escapes.
            keys = rng.random(len(free)) ** (1.0 / weights_all[free])
            free = free[np.argsort(-keys, kind="stable")]
        if not nat_ok:
            # A skip ahead within a run that has no way out has none either.
            tg = targets[free]
            free = free[(tg < cur) | (tg > walker.run_end[cur])]
        for e in free[:64]:
            if walker.escapes(int(targets[e]), t, rem - 1):
                return int(e)
        if nat_ok:
            return int(natural[0])
        return int(free[0]) if len(free) else None

    def walk_to(t0):
        while base + len(nodes) > t0:
            last_visit[nodes.pop()] = undo.pop()
            runs.pop()

    nodes.append(g.entry)
    undo.append(int(last_visit[g.entry]))
    runs.append(0)
    last_visit[g.entry] = base
    horizon = _plan_horizon(num_frames - base - 1, N)
    retries, span, ok_until = 0, tabu, 0
    level = 0  # index into END_LEVELS; grows when a planned ending fails
    while base + len(nodes) < num_frames:
        t = base + len(nodes)
        rem = num_frames - t  # steps still to take, this one included
        cur = nodes[-1]
        if plan is None and rem <= horizon:
            plan = (t,) + make_plan(cur, rem)
        e = choose(cur, t, rem, runs[-1])
        if e is not None and t >= ok_until:
            retries, span = 0, tabu  # past the dead end that caused the last roll-back
        if e is None and retries < budget and info["backtracks"] < total_budget:
            # Roll back and walk again with fresh draws; each failure in a row looks
            # twice as far back for the choice that led here.
            if retries == 0:
                ok_until = t + 1
            retries += 1
            info["backtracks"] += 1
            t0 = max(base + 1, t - span)
            span = min(2 * span, num_frames)
            walk_to(t0)
            if plan is not None and t0 <= plan[0]:
                # The planned ending did not work out: allow ends a little farther.
                plan = None
                level = min(level + 1, len(END_LEVELS) - 1)
            continue
        if e is None:
            # Nothing worked: the jump whose target was played longest ago.
            edges = allowed(cur, rem)
            if len(edges) == 0:
                edges = np.arange(g.indptr[cur], g.indptr[cur + 1])
            e = int(edges[np.argmin(last_visit[targets[edges]])])
            info["tabu_violations"] += 1
            retries, span = 0, tabu
        nxt = int(targets[e])
        nodes.append(nxt)
        undo.append(int(last_visit[nxt]))
        runs.append(0 if is_tr[e] else runs[-1] + 1)
        last_visit[nxt] = t
    frames = np.concatenate((np.asarray(out, dtype=np.int64), g.frames[np.asarray(nodes, dtype=np.int64)]))
    return (frames, info) if return_info else frames


# -- synthesis --------------------------------------------------------------------------------

@dataclass
class LoopReport:
    """Figures of a synthesized hurt loop.

    nodes, edges        size of the pruned graph (edges include natural successors)
    transitions_used    number of transitions the walk took
    worst_transition_cost  largest posture distance among them (motion units; 0 if none)
    reference_frame     the §8.1 reference frame (the loop's first frame)
    first, last         the loop range searched (inclusive source frames)
    delta, d_threshold  posture-distance limits used (motion units)
    seconds             timings of each step
    frames              source frame of every output frame ``(num_frames,)``
    transitions         ``(output frame, from source frame, to source frame, cost)``
    end_frame           source frame of the last output frame
    end_distance        posture distance of the output's last frame to the reference (or
                        to ``end_frame``'s posture when one was asked for), motion units
    best_end_distance   the smallest such distance the graph allowed for this length
    kept_frames         frames kept by §8.1 (graph nodes before pruning)
    graph_transitions   transition edges of the pruned graph
    tabu_violations     transitions the walk was forced to take although tabu
    backtracks          roll-backs the walk needed to keep its tabu
    speed_threshold     ground-speed threshold used (motion units per second)
    blend_frames        length of each transition blend
    figure_height       the figure's height (motion units), for relative figures
    """

    nodes: int
    edges: int
    transitions_used: int
    worst_transition_cost: float
    reference_frame: int
    first: int
    last: int
    delta: float
    d_threshold: float
    seconds: dict
    frames: np.ndarray = None
    transitions: list = field(default_factory=list)
    end_frame: int = -1
    end_distance: float = 0.0
    best_end_distance: float = 0.0
    kept_frames: int = 0
    graph_transitions: int = 0
    tabu_violations: int = 0
    backtracks: int = 0
    speed_threshold: float = 0.0
    blend_frames: int = 0
    figure_height: float = 0.0


def _fade(m: np.ndarray, length: int) -> np.ndarray:
    """Weight of a transition offset ``m`` frames after it: 1 at 0, easing to 0 at ``length``."""
    x = np.clip(np.asarray(m, dtype=float) / max(length, 1), 0.0, 1.0)
    return 0.5 * (1.0 + np.cos(np.pi * x))


def blend_transitions(motion: Motion, frames, blend_frames: int, *,
                      root_settle_frames: int = None) -> Motion:
    """The source ``frames`` played in order, with every jump blended so it does not pop.

    At each jump the pose the old run would have shown next (its natural successor) is
    taken as the start, and the difference to the new run is faded out over
    ``blend_frames`` with an ease-in-ease-out weight: slerp from that offset to
    identity on every joint's local rotation (shorter arc), lerp on local
    translations.  The root-motion joint's ground-plane position is carried on
    continuously at the jump and eased back onto the source over
    ``root_settle_frames`` (default 1 s), so a stationary figure neither jumps nor
    drifts away over a long loop; its height follows the clip.  Does not mutate
    ``motion``.
    """
    frames = np.asarray(frames, dtype=np.int64)
    n = len(frames)
    F = motion.num_frames
    if root_settle_frames is None:
        root_settle_frames = max(1, int(round(ROOT_SETTLE_SECONDS * motion.fps)))
    b = max(1, int(blend_frames))
    settle = max(1, int(root_settle_frames))
    rot_src, tr_src = motion.rotations, motion.translations
    g_axes = list(motion.ground_axes)
    src_root = motion.root_positions()[:, g_axes]
    J = rot_src.shape[1]
    ident = quat.identity((J,))

    rot = rot_src[frames].copy()
    tr = tr_src[frames].copy()
    jumps = np.nonzero(frames[1:] != frames[:-1] + 1)[0] + 1
    # Offsets per jump, in order, because a jump can fall inside the previous one's
    # blend: the start pose is what the output would have shown next, offset included.
    DQ = np.empty((len(jumps), J, 4))
    DT = np.empty((len(jumps), J, 3))
    DG = np.empty((len(jumps), 2))
    for n_j, k in enumerate(jumps):
        c = min(int(frames[k - 1]) + 1, F - 1)
        if n_j:
            m = k - jumps[n_j - 1]
            w = _fade(m, b)
            off_q = quat.slerp(ident, DQ[n_j - 1], np.full(J, w))
            off_t = w * DT[n_j - 1]
            off_g = _fade(m, settle) * DG[n_j - 1]
        else:
            off_q, off_t, off_g = ident, 0.0, 0.0
        s = frames[k]
        DQ[n_j] = quat.normalize(quat.mul(quat.mul(off_q, rot_src[c]), quat.conjugate(rot_src[s])))
        DT[n_j] = tr_src[c] + off_t - tr_src[s]
        DG[n_j] = src_root[c] + off_g - src_root[s]
    ground = np.zeros((n, 2))
    if len(jumps):
        seg = np.searchsorted(jumps, np.arange(n), side="right") - 1
        has = seg >= 0
        m = np.arange(n) - jumps[np.maximum(seg, 0)]
        w = np.where(has, _fade(m, b), 0.0)
        act = np.nonzero(w > 0)[0]
        if len(act):
            dq = DQ[seg[act]]
            wa = np.broadcast_to(w[act, None], dq.shape[:2])
            off = quat.slerp(np.broadcast_to(ident, dq.shape), dq, wa)
            rot[act] = quat.normalize(quat.mul(off, rot[act]))
            tr[act] += w[act, None, None] * DT[seg[act]]
        wg = np.where(has, _fade(m, settle), 0.0)
        ground[has] = wg[has, None] * DG[seg[has]]
    # Pin the root-motion joint's ground position to the source's plus the carried
    # offset, through its own translation (in its parent's frame), so a still joint
    # above it (Bandai's joint_Root) stays still and stays the one that does not move.
    hip = motion.hips_index()
    pos, grot = motion.replace(translations=tr, rotations=rot).forward_kinematics()
    shift = np.zeros((n, 3))
    shift[:, g_axes] = src_root[frames] + ground - pos[:, hip, g_axes]
    parent = motion.skeleton.parents[hip]
    tr[:, hip] += shift if parent < 0 else quat.rotate(quat.conjugate(grot[:, parent]), shift)
    return motion.replace(skeleton=motion.skeleton.copy(), translations=tr, rotations=rot,
                          warnings=list(motion.warnings))


@dataclass
class LoopGraph:
    """A loop range made ready for walks: its §8.1 selection and §8.2 graph, with the
    world pose and root-relative positions they were measured on and the timings."""

    selection: LoopSelection
    graph: MotionGraph
    world: tuple
    positions: np.ndarray
    seconds: dict


def loop_graph(motion: Motion, first: int, last: int, delta: float = None, d_threshold: float = None, *,
               speed_threshold: float = None, remove_heading: bool = False, minima: str = None,
               coverage: float = COVERAGE, min_gap: int = None, tabu_seconds: float = TABU_SECONDS,
               world=None) -> LoopGraph:
    """:func:`selective_loop` then :func:`build_graph` on ``first .. last`` (backward
    jumps shorter than the tabu window left out), as :func:`synthesize_loop` does;
    ``world`` may pass ``motion.forward_kinematics()``."""
    world = world if world is not None else motion.forward_kinematics()
    t = time.perf_counter()
    positions = root_relative_positions(motion, remove_heading=remove_heading, world=world)
    sel = selective_loop(motion, first, last, delta, speed_threshold=speed_threshold, world=world,
                         positions=positions)
    seconds = {"select": time.perf_counter() - t}
    graph = build_graph(motion, sel.frames, d_threshold, reference=sel.reference, min_gap=min_gap,
                        min_back=int(round(tabu_seconds * motion.fps)) + 1, minima=minima,
                        coverage=coverage, world=world, positions=positions)
    seconds.update({"graph_" + k: v for k, v in graph.seconds.items() if k != "total"})
    return LoopGraph(sel, graph, world, positions, seconds)


def synthesize_loop(motion: Motion, num_frames: int, first: int = None, last: int = None, seed=0,
                    delta: float = None, d_threshold: float = None, blend_frames: int = None, *,
                    search=None, search_seconds=None, end_frame: int = None,
                    remove_heading: bool = False, minima: str = None, coverage: float = COVERAGE,
                    tabu_seconds: float = TABU_SECONDS, min_run_seconds: float = MIN_RUN_SECONDS,
                    mean_run_seconds: float = MEAN_RUN_SECONDS,
                    root_settle_seconds: float = ROOT_SETTLE_SECONDS,
                    speed_threshold: float = None, min_gap: int = None, prepared: LoopGraph = None) -> tuple:
    """The hurt loop (§8): ``(Motion of exactly num_frames frames, LoopReport)``.

    ``first``/``last`` (inclusive) give the loop range; by default it is
    :func:`longest_stationary_stretch` within ``search``/``search_seconds``.  Then
    :func:`selective_loop` (``delta``, ``speed_threshold``), :func:`build_graph`
    (``d_threshold``, ``coverage``, ``min_gap``, ``minima``, ``remove_heading``;
    backward jumps shorter than the tabu window are left out), :func:`random_walk`
    (``seed``, ``tabu_seconds``, ``min_run_seconds``, ``mean_run_seconds``,
    ``end_frame``) and :func:`blend_transitions` (``blend_frames``, default 0.1 s of
    frames but at least 2; ``root_settle_seconds``).  ``prepared``: the
    :func:`loop_graph` of these same arguments, when the caller has it already.  The output starts at the
    reference posture and ends at or near the posture of ``end_frame`` (any source
    frame; default the reference), so it can hand over to the next stage.  Frame order
    inside natural runs is the source's.  The result has the input's skeleton (a
    copy), fps, axes and unit.  Does not mutate ``motion``.
    """
    t0 = time.perf_counter()
    seconds = {}
    world = prepared.world if prepared is not None else motion.forward_kinematics()
    if speed_threshold is None:
        speed_threshold = default_speed_threshold(motion)
    if prepared is not None and (first is None or last is None):
        raise ValueError("synthesize_loop: 'prepared' needs the first and last it was made from")
    if prepared is None and (first is None or last is None):
        f0, l0 = longest_stationary_stretch(motion, search=search, search_seconds=search_seconds,
                                            speed_threshold=speed_threshold, world=world)
        first = f0 if first is None else first
        last = l0 if last is None else last
    seconds["stretch"] = time.perf_counter() - t0

    if prepared is None:
        prepared = loop_graph(motion, first, last, delta, d_threshold, speed_threshold=speed_threshold,
                              remove_heading=remove_heading, minima=minima, coverage=coverage, min_gap=min_gap,
                              tabu_seconds=tabu_seconds, world=world)
    sel, graph, positions = prepared.selection, prepared.graph, prepared.positions
    seconds.update(prepared.seconds)

    t = time.perf_counter()
    end_posture = None if end_frame is None else positions[int(end_frame)]
    if blend_frames is None:
        blend_frames = max(2, int(round(BLEND_SECONDS * motion.fps)))
    frames, info = random_walk(graph, num_frames, seed, tabu_seconds=tabu_seconds,
                               min_run_seconds=min_run_seconds, mean_run_seconds=mean_run_seconds,
                               end_posture=end_posture, end_run=blend_frames, return_info=True)
    seconds["walk"] = time.perf_counter() - t

    t = time.perf_counter()
    settle = max(1, int(round(root_settle_seconds * motion.fps)))
    out = blend_transitions(motion, frames, blend_frames, root_settle_frames=settle)
    out.name = f"{motion.name} hurt loop" if motion.name else "hurt loop"
    seconds["blend"] = time.perf_counter() - t

    jumps = np.nonzero(frames[1:] != frames[:-1] + 1)[0] + 1
    trans = []
    for k in jumps:
        try:
            c = graph.edge_cost(int(frames[k - 1]), int(frames[k]))
        except KeyError:  # a jump inside the lead-in, from a node outside the component
            c = float(posture_distance(positions[frames[k - 1]], positions[frames[k] - 1]))
        trans.append((int(k), int(frames[k - 1]), int(frames[k]), c))
    # Measured on the output itself (its last frame), without heading removal.
    plain = root_relative_positions(motion, world=world) if remove_heading else positions
    goal = plain[sel.reference if end_frame is None else int(end_frame)]
    # (The source's root-motion joint: a one-frame motion cannot tell which joint moves.)
    last_pos = out.frames(num_frames - 1).world_positions()[0]
    hip = motion.hips_index()
    end_distance = float(posture_distance((last_pos - last_pos[hip])[body_joints(motion)], goal))
    seconds["total"] = time.perf_counter() - t0
    report = LoopReport(
        nodes=graph.num_nodes, edges=graph.num_edges, transitions_used=len(trans),
        worst_transition_cost=max((c for *_, c in trans), default=0.0),
        reference_frame=sel.reference, first=int(first), last=int(last), delta=sel.delta,
        d_threshold=graph.d_threshold, seconds=seconds, frames=frames, transitions=trans,
        end_frame=int(frames[-1]), end_distance=end_distance,
        best_end_distance=float(info.get("best_end_distance", end_distance)),
        kept_frames=len(sel.frames), graph_transitions=graph.num_transitions,
        tabu_violations=info["tabu_violations"], backtracks=info["backtracks"],
        speed_threshold=float(speed_threshold), blend_frames=int(blend_frames),
        figure_height=motion.figure_height())
    return out, report
