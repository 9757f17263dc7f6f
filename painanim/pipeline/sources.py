"""Where every result frame comes from: :class:`SourceFrames` (docs/design.md §8).

For each result frame, the walk and reaction frames (at the output rate, on the result
skeleton) it is made from; inside a blend between two runs of one clip (a motion-graph
transition, a jump of the looped walk, the recovery's join) the incoming frame too.
NaN where a clip does not feed the frame.  The quality figures measure "the source
frames around a transition" through it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Columns of :meth:`SourceFrames.array` (``PainResult.extras["source_frames"]``).
WALK_A, WALK_B, REACTION_A, REACTION_B = range(4)


@dataclass
class SourceFrames:
    """Four ``(F,)`` float arrays: ``walk`` and ``walk_in`` (the incoming walk frame
    inside a jump's blend), ``reaction`` and ``reaction_in`` (likewise)."""

    walk: np.ndarray
    walk_in: np.ndarray
    reaction: np.ndarray
    reaction_in: np.ndarray

    @classmethod
    def empty(cls, num_frames: int) -> SourceFrames:
        """``num_frames`` frames fed by nothing (all NaN)."""
        return cls(*(np.full(int(num_frames), np.nan) for _ in range(4)))

    @classmethod
    def concat(cls, parts) -> SourceFrames:
        """The frames of ``parts`` one after another (new arrays)."""
        parts = list(parts)
        return cls(*(np.concatenate([getattr(p, name) for p in parts]) for name in cls.columns()))

    @staticmethod
    def columns() -> tuple:
        return ("walk", "walk_in", "reaction", "reaction_in")

    def __len__(self) -> int:
        return len(self.walk)

    def array(self) -> np.ndarray:
        """``(F, 4)``, columns ``WALK_A, WALK_B, REACTION_A, REACTION_B``."""
        return np.column_stack([getattr(self, name) for name in self.columns()])

    def walk_columns(self) -> np.ndarray:
        """``(F, 2)``: the walk frames (shown, incoming)."""
        return np.column_stack((self.walk, self.walk_in))

    def reaction_columns(self) -> np.ndarray:
        """``(F, 2)``: the reaction frames (shown, incoming)."""
        return np.column_stack((self.reaction, self.reaction_in))

    def inside_blend(self) -> np.ndarray:
        """``(F,)`` bool: frames inside a blend between two runs of one clip."""
        return np.isfinite(self.walk_in) | np.isfinite(self.reaction_in)
