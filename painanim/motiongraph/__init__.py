"""The stationary hurt loop: selective looping and a motion graph (paper §8).

After the impact the character has to stay in place for as long as the pain lasts
(``t_stationary``), without freezing and without a visible repetition.  The paper
(§8.1, §8.2; ``docs/design.md §5``) loops a stationary part of the recovery clip
through a motion graph, one module per step:

1. :mod:`.stationary` (§8.1): **stationary frames**, where the root-motion joint's
   ground-plane speed is below a threshold in the motion's own units;
   :func:`longest_stationary_stretch` finds the default loop range.  **Selective
   looping** (:func:`selective_loop`): inside the loop range, non-stationary frames are
   trimmed; the first remaining posture is the reference; postures farther than
   ``delta`` from it are dropped.
2. :mod:`.distance` (§8.1): **posture distance** = sum over joints of the Euclidean
   distances between root-relative joint positions (:func:`posture_distance`), computed
   in cache-sized blocks that keep only the pairs below a threshold
   (:func:`transition_candidates`).
3. :mod:`.graph` and :mod:`.prune` (§8.2, Kovar et al. 2002): the **motion graph**
   (:func:`build_graph`) of natural successors and non-trivial transitions, its
   threshold chosen by the coverage of its back-jump cycles, pruned to its largest
   strongly connected component (iterative Tarjan) so a walk never dead-ends.
4. :mod:`.walk`: the seeded **random walk** (:func:`random_walk`) that keeps a tabu
   window, so no one-second window repeats back to back, and plans its final approach
   so it ends at or near the reference posture.
5. :mod:`.synthesis`: the walk's frames **blended** at each transition
   (:func:`blend_transitions`), the root carried continuously across them
   (:func:`synthesize_loop`, :func:`loop_graph`).
6. :mod:`.variation`: seeded **variation** on top (:func:`vary`): timing 0.9-1.1x and a slow
   rocking of the trunk, faded out at both ends; :mod:`.repeat` measures what still
   repeats (:func:`motion_repeats`: 0.5-s windows that reappear within 1 cm, any offset).

Beyond the paper: the heading can optionally be removed from the posture distance
(``remove_heading=True``); it is off by default because the loop plays every frame in
its own source orientation, so a heading difference is a real visual difference that a
transition would have to swing through.

Nothing here mutates its inputs.  Frame indices are source-frame indices of the input
Motion (0-based); ranges given as ``(first, last)`` are inclusive, ``(start, stop)``
search windows are half-open like Python slices.
"""

from .defaults import (
    BLEND_SECONDS,
    BLOCK_BYTES,
    COVERAGE,
    DELTA_HEIGHT_FRACTION,
    END_LEVELS,
    END_TOLERANCE,
    MEAN_RUN_SECONDS,
    MIN_GAP_SECONDS,
    MIN_RUN_SECONDS,
    ROOT_SETTLE_SECONDS,
    SMOOTH_SECONDS,
    STATIONARY_HEIGHTS_PER_SECOND,
    TABU_SECONDS,
    THRESHOLD_HEIGHT_FRACTION,
)
from .distance import body_joints, posture_distance, root_relative_positions, transition_candidates
from .graph import (
    MotionGraph,
    build_graph,
    coverage_threshold,
    default_min_back,
    default_min_gap,
    threshold_cap,
)
from .prune import strongly_connected_components
from .repeat import REPEAT_TOLERANCE_M, REPEAT_WINDOW_SECONDS, Repeats, motion_repeats, repeated_windows
from .stationary import (
    LoopSelection,
    default_delta,
    default_speed_threshold,
    ground_speed,
    longest_stationary_stretch,
    runs,
    selective_loop,
    stationary_frames,
)
from .synthesis import LoopGraph, LoopReport, blend_transitions, loop_graph, synthesize_loop
from .variation import vary
from .walk import random_walk

__all__ = [
    "BLEND_SECONDS", "BLOCK_BYTES", "COVERAGE", "DELTA_HEIGHT_FRACTION", "END_LEVELS", "END_TOLERANCE",
    "MEAN_RUN_SECONDS", "MIN_GAP_SECONDS", "MIN_RUN_SECONDS", "ROOT_SETTLE_SECONDS", "SMOOTH_SECONDS",
    "STATIONARY_HEIGHTS_PER_SECOND", "TABU_SECONDS", "THRESHOLD_HEIGHT_FRACTION",
    "body_joints", "posture_distance", "root_relative_positions", "transition_candidates",
    "MotionGraph", "build_graph", "coverage_threshold", "default_min_back", "default_min_gap", "threshold_cap",
    "strongly_connected_components",
    "LoopSelection", "default_delta", "default_speed_threshold", "ground_speed", "longest_stationary_stretch",
    "runs", "selective_loop", "stationary_frames",
    "LoopGraph", "LoopReport", "blend_transitions", "loop_graph", "synthesize_loop",
    "random_walk", "vary",
    "REPEAT_TOLERANCE_M", "REPEAT_WINDOW_SECONDS", "Repeats", "motion_repeats", "repeated_windows",
]
