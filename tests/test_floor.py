"""One floor (docs/design.md §8): the walk stages stand where the reaction stands.

Measured independently of painanim.contacts: per stage, the median height of the lowest
foot point (ankles, toes) over frames where it is planted (the design's stance rule: within
3 cm of its 5th percentile and slower than 0.4 m/s), against the reaction clip's own.
Blender space (metres), default settings, the boxing clip as the reaction.
"""

import numpy as np
import pytest
from clips import read_clip

from painanim import pipeline, roles, space

WALKS = {"cmu": "cmu/cmu_131_01_start_walk_stop.bvh", "bandai_normal": "bandai/bandai_d2_walk_normal.bvh",
         "bandai_tired": "bandai/bandai_d1_walk_tired.bvh", "bandai_exhausted": "bandai/bandai_d2_walk_exhausted.bvh"}


def _stance_floor(motion, pos):
    sk = motion.skeleton
    rm = roles.detect(sk)
    feet = [rm.index(r, sk) for r in ("foot_l", "foot_r", "toe_l", "toe_r")]
    z = pos[:, feet, 2]
    k = np.argmin(z, axis=1)
    low = z[np.arange(len(k)), k]
    speed = np.linalg.norm(np.gradient(pos[:, feet], axis=0), axis=-1)[np.arange(len(k)), k] * motion.fps
    stance = (speed < 0.4) & (low < np.percentile(low, 5) + 0.03)
    return float(np.median(low[stance]))


@pytest.fixture(scope="module")
def boxing():
    return space.to_blender(read_clip("assimp/boxing_hit_stagger_fall_getup.bvh"))


@pytest.mark.parametrize("walk", list(WALKS))
def test_walk_stages_stand_on_the_reactions_floor(boxing, walk):
    r = pipeline.make_it_hurt(space.to_blender(read_clip(WALKS[walk])), boxing)
    reaction = r.extras["reaction"]
    floor = _stance_floor(reaction, reaction.world_positions())
    pos = r.motion.world_positions()
    # the CMU walk's own stance height varies by ~3 cm along the clip (its gait cycle
    # comes from later frames than its start): the return gets that margin
    limits = {"approach": 0.015, "lower_return": 0.015, "return": 0.03 if walk == "cmu" else 0.015}
    for name, limit in limits.items():
        _, a, b = r.stage(name)
        got = _stance_floor(r.motion, pos[a:b + 1])
        assert abs(got - floor) <= limit, f"{name}: floor {got:.3f} m vs the reaction's {floor:.3f} m"
