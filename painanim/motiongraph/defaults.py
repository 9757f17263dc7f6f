"""Defaults of the hurt loop, all relative to the figure so they hold in any unit."""

import numpy as np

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
