"""The motion graph (paper §8.2, Kovar et al. 2002).

Nodes are the kept frames; edges are the natural successors ``i -> i+1`` and
transitions ``i -> j+1`` wherever ``distance(i, j) < d_threshold``, except trivial ones
(skips ahead of less than 0.25 s, jumps back shorter than the walk's tabu window).  The
default threshold is the smallest at which the back-jump cycles cover 60 % of the kept
frames, capped at a mean of 4 % of the figure height per joint.  The graph is pruned to
its largest strongly connected component so a walk never dead-ends.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ..motion import Motion
from .defaults import BLOCK_BYTES, COVERAGE, MIN_GAP_SECONDS, TABU_SECONDS, THRESHOLD_HEIGHT_FRACTION
from .distance import (
    _matrix_minima,
    _row_minima,
    body_joints,
    posture_distance,
    root_relative_positions,
    transition_candidates,
)
from .prune import csr, largest_component, lead_in, strongly_connected_components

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
    seconds["prepare"] = time.perf_counter() - t0

    t = time.perf_counter()
    limit = threshold_cap(motion) if d_threshold is None else float(d_threshold)
    a, b, d = transition_candidates(positions[U], limit, block_bytes=block_bytes)
    seconds["distances"] = time.perf_counter() - t

    t = time.perf_counter()
    tr_src, tr_dst, tr_cost = _transitions(frames, U, a, b, d, minima, min_gap, min_back)
    if d_threshold is None:
        run_id = np.concatenate(([0], np.cumsum(np.diff(frames) != 1)))
        d_threshold = coverage_threshold(tr_src, tr_dst, tr_cost, run_id, len(frames), coverage=coverage,
                                         cap=limit)
        ok = tr_cost < d_threshold
        tr_src, tr_dst, tr_cost = tr_src[ok], tr_dst[ok], tr_cost[ok]
    d_threshold = float(d_threshold)
    seconds["threshold"] = time.perf_counter() - t

    t = time.perf_counter()
    edges = _edges(frames, tr_src, tr_dst, tr_cost)
    kept, (indptr, targets, costs, transition), path, entry = _prune(frames, positions, reference, edges,
                                                                     d_threshold)
    seconds["graph"] = time.perf_counter() - t
    seconds["total"] = time.perf_counter() - t0
    return MotionGraph(frames=frames[kept], indptr=indptr, targets=targets, costs=costs, transition=transition,
                       positions=positions[frames[kept]].copy(), fps=motion.fps, reference_frame=reference,
                       reference_posture=positions[reference].copy(), lead_in=path, entry=entry,
                       d_threshold=d_threshold, min_gap=min_gap, min_back=min_back, kept_frames=len(frames),
                       candidates=len(tr_src), seconds=seconds)


def _minima(a: np.ndarray, b: np.ndarray, d: np.ndarray, n: int, minima) -> tuple:
    """Which candidate pairs stand for a transition in each direction: ``(from_a, from_b)``.

    Raises ValueError for an unknown ``minima`` (see :func:`build_graph`).
    """
    if minima == "row":
        return _row_minima(a, b, d, n)
    if minima == "matrix":
        keep = _matrix_minima(a, b, d, n)
        return keep, keep
    if minima is None:
        keep = np.ones(len(a), bool)
        return keep, keep
    raise ValueError(f"minima must be 'row', 'matrix' or None, got {minima!r}")


def _transitions(frames: np.ndarray, U: np.ndarray, a, b, d, minima, min_gap: int, min_back: int) -> tuple:
    """The non-trivial transitions of the candidate pairs: ``(src node, dst node, cost)``.

    ``(a, b, d)`` are candidate pairs of the compared frames ``U`` (indices into it)
    with their distances.  Each symmetric pair stands for two transitions,
    ``U[a] -> U[b]+1`` and ``U[b] -> U[a]+1``, kept when both ends are graph
    ``frames``, ``minima`` allows it and it skips at least ``min_gap`` frames ahead or
    jumps at least ``min_back`` frames back.  Nodes index the sorted ``frames``.
    """
    from_a, from_b = _minima(a, b, d, len(U), minima)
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
    return np.searchsorted(frames, fr_src), np.searchsorted(frames, fr_dst), tr_cost


def _edges(frames: np.ndarray, tr_src, tr_dst, tr_cost) -> tuple:
    """Every edge of the unpruned graph: ``(src, dst, cost, is_transition)`` over node indices.

    The natural successors (consecutive kept frames, cost 0) come first, then the
    transitions in their given order.
    """
    nat = np.nonzero(np.diff(frames) == 1)[0]
    src = np.concatenate((nat, tr_src))
    dst = np.concatenate((nat + 1, tr_dst))
    cost = np.concatenate((np.zeros(len(nat)), tr_cost))
    is_tr = np.concatenate((np.zeros(len(nat), bool), np.ones(len(tr_src), bool)))
    return src, dst, cost, is_tr


def _prune(frames: np.ndarray, positions: np.ndarray, reference: int, edges: tuple, d_threshold: float) -> tuple:
    """The largest strongly connected component and the way into it from ``reference``.

    ``edges`` are :func:`_edges` of the unpruned graph.  Returns ``(kept, csr, lead_in,
    entry)``: the kept node indices (into ``frames``), the component's edges as
    :func:`prune.csr` ``(indptr, targets, costs, transition)`` in its own node indices,
    the lead-in source frames and the entry node.  The entry is where the shortest
    path from the reference (when it is a node) leads in, otherwise the kept node
    nearest in posture to it.  Raises ValueError when no component has a cycle.
    """
    src, dst, cost, is_tr = edges
    N0 = len(frames)
    inside = largest_component(N0, src, dst)
    if inside.sum() < 2:
        raise ValueError(f"the motion graph has no cycle (d_threshold={d_threshold:g} too small?)")
    path, entry = np.zeros(0, np.int64), None
    r = int(np.searchsorted(frames, reference))
    if r < N0 and frames[r] == reference:
        path, entry = lead_in(N0, src, dst, r, inside)
    kept = np.nonzero(inside)[0]
    if entry is None:
        dist_ref = posture_distance(positions[frames[kept]], positions[reference])
        entry = int(kept[np.argmin(dist_ref)])
    new_index = np.full(N0, -1)
    new_index[kept] = np.arange(len(kept))
    e_ok = inside[src] & inside[dst]
    pruned = csr(len(kept), new_index[src[e_ok]], new_index[dst[e_ok]], cost[e_ok], is_tr[e_ok])
    return kept, pruned, frames[path], int(new_index[entry])
