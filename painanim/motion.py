"""Skeleton and Motion: the data model every PainAnim algorithm works on.

See the package docstring for the conventions (shapes, wxyz quaternions, axes, units).
A Skeleton is the rest pose (joint names, parents, offsets) plus what a BVH file says
about its channels, so a Motion can be written back as the file stated it.  A Motion is
a Skeleton animated: local translations ``(F, J, 3)`` and local rotations ``(F, J, 4)``.
Forward kinematics is vectorised over frames with one pass over the joints in parent
order.  Nothing here mutates its inputs; ``Motion.copy`` and ``Motion.replace`` give
new Motions.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from dataclasses import replace as _dc_replace

import numpy as np

from . import quat

UP_AXES = ("X", "Y", "Z")


def axis_index(axis: str) -> int:
    """0, 1 or 2 for "X", "Y", "Z" (a leading sign is ignored)."""
    return UP_AXES.index(axis.strip("+-").upper())


@dataclass(eq=False)
class Skeleton:
    """A joint hierarchy at rest.

    names        joint names, unique, ``(J,)``
    parents      parent index per joint, -1 for a root; parents come before children;
                 joint 0 is the root (a BVH file with several ROOTs, several figures,
                 has more roots after it, each with its joints)
    offsets      rest offset of each joint from its parent, in the parent's frame ``(J, 3)``
                 (for the root: its rest position)
    end_sites    offset of the joint's End Site, ``(J, 3)``, NaN where the joint has none
    rot_orders   Euler order of each joint's rotation channels as the file lists them
                 ("ZXY", ...); "" when the joint has no rotation channels
    position_channels  which joints carry position channels ``(J,)`` bool
    channel_layout     per joint, the file's channel kinds in file order (0-2 position
                 X/Y/Z, 3-5 rotation X/Y/Z), or None; kept so a write repeats the file
    """

    names: list
    parents: np.ndarray
    offsets: np.ndarray
    end_sites: np.ndarray = None
    rot_orders: list = None
    position_channels: np.ndarray = None
    channel_layout: list = None

    def __post_init__(self):
        self.names = list(self.names)
        self.parents = np.asarray(self.parents, dtype=np.int64)
        self.offsets = np.asarray(self.offsets, dtype=float).reshape(-1, 3)
        n = len(self.names)
        if self.end_sites is None:
            self.end_sites = np.full((n, 3), np.nan)
        self.end_sites = np.asarray(self.end_sites, dtype=float).reshape(-1, 3)
        if self.rot_orders is None:
            self.rot_orders = ["ZXY"] * n
        self.rot_orders = list(self.rot_orders)
        if self.position_channels is None:
            self.position_channels = np.arange(n) == 0
        self.position_channels = np.asarray(self.position_channels, dtype=bool)
        if not (len(self.parents) == len(self.offsets) == len(self.end_sites) == n
                == len(self.rot_orders) == len(self.position_channels)):
            raise ValueError("Skeleton arrays disagree on the number of joints")
        if n == 0:
            raise ValueError("a Skeleton needs at least one joint")
        if self.parents[0] != -1 or np.any(self.parents[1:] >= np.arange(1, n)) or np.any(self.parents[1:] < -1):
            raise ValueError("joint 0 must be a root (parent -1) and parents must precede children")
        if len(set(self.names)) != n:
            raise ValueError("joint names must be unique")

    def __len__(self) -> int:
        return len(self.names)

    @property
    def num_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        """Index of the joint called ``name`` (KeyError naming it if absent)."""
        try:
            return self.names.index(name)
        except ValueError:
            raise KeyError(f"no joint named {name!r}") from None

    def children(self, j: int) -> list:
        return [int(c) for c in np.nonzero(self.parents == j)[0]]

    def descendants(self, j: int) -> list:
        """``j`` and every joint below it."""
        inside = np.zeros(len(self), dtype=bool)
        inside[j] = True
        for c in range(j + 1, len(self)):
            if inside[self.parents[c]]:
                inside[c] = True
        return [int(i) for i in np.nonzero(inside)[0]]

    def chain(self, j: int) -> list:
        """Joint indices from the root down to ``j``."""
        out = []
        while j >= 0:
            out.append(int(j))
            j = int(self.parents[j])
        return out[::-1]

    def rest_positions(self) -> np.ndarray:
        """World positions ``(J, 3)`` of the joints in the all-identity rest pose."""
        p = np.zeros((len(self), 3))
        for j in range(len(self)):
            par = self.parents[j]
            p[j] = self.offsets[j] if par < 0 else p[par] + self.offsets[j]
        return p

    def bone_lengths(self) -> np.ndarray:
        """Length of the offset of each joint from its parent (0 for the root)."""
        lengths = np.linalg.norm(self.offsets, axis=-1)
        lengths[self.parents < 0] = 0.0
        return lengths

    def copy(self) -> Skeleton:
        return Skeleton(list(self.names), self.parents.copy(), self.offsets.copy(),
                        self.end_sites.copy(), list(self.rot_orders), self.position_channels.copy(),
                        None if self.channel_layout is None else [list(c) for c in self.channel_layout])

    def same_structure(self, other: Skeleton) -> bool:
        return self.names == other.names and np.array_equal(self.parents, other.parents)


@dataclass(eq=False)
class Motion:
    """A Skeleton animated over ``F`` frames.

    translations  local joint translations ``(F, J, 3)``; for joints without position
                  channels this is the skeleton's rest offset on every frame
    rotations     local joint rotations ``(F, J, 4)``, wxyz, unit
    fps           frames per second
    up            "Y" (BVH as read) or "Z" (Blender space)
    unit          "file" (numbers as the file states them) or "m"
    forward       the axis the character's rest pose faces (informative; heading is
                  measured from the motion itself)
    name          a label, usually the file's stem
    """

    skeleton: Skeleton
    translations: np.ndarray
    rotations: np.ndarray
    fps: float
    up: str = "Y"
    unit: str = "file"
    forward: str = "Z"
    name: str = ""
    warnings: list = field(default_factory=list)

    def __post_init__(self):
        self.translations = np.asarray(self.translations, dtype=float)
        self.rotations = np.asarray(self.rotations, dtype=float)
        J = len(self.skeleton)
        if self.translations.ndim != 3 or self.translations.shape[1:] != (J, 3):
            raise ValueError(f"translations must be (F, {J}, 3), got {self.translations.shape}")
        if self.rotations.shape != self.translations.shape[:2] + (4,):
            raise ValueError(f"rotations must be (F, {J}, 4), got {self.rotations.shape}")
        self.fps = float(self.fps)
        if not self.fps > 0:
            raise ValueError("fps must be positive")
        axis_index(self.up)

    # -- basic facts -------------------------------------------------------------------
    @property
    def num_frames(self) -> int:
        return self.rotations.shape[0]

    def __len__(self) -> int:
        return self.num_frames

    @property
    def root_translation(self) -> np.ndarray:
        """The root joint's translation ``(F, 3)``."""
        return self.translations[:, 0]

    @property
    def up_index(self) -> int:
        return axis_index(self.up)

    @property
    def ground_axes(self) -> tuple:
        """The two axes spanning the ground plane (normal to ``up``)."""
        u = self.up_index
        return tuple(i for i in range(3) if i != u)

    @property
    def up_vector(self) -> np.ndarray:
        v = np.zeros(3)
        v[self.up_index] = 1.0
        return v

    # -- copies --------------------------------------------------------------------------
    def copy(self) -> Motion:
        return _dc_replace(self, skeleton=self.skeleton.copy(), translations=self.translations.copy(),
                           rotations=self.rotations.copy(), warnings=list(self.warnings))

    def replace(self, **changes) -> Motion:
        """A new Motion with some fields replaced (arrays are not copied)."""
        return _dc_replace(self, **changes)

    def frames(self, start: int, stop: int = None) -> Motion:
        """Frames ``start .. stop-1`` as a new Motion (copies)."""
        sl = slice(start, stop)
        return self.replace(translations=self.translations[sl].copy(), rotations=self.rotations[sl].copy())

    def take(self, indices) -> Motion:
        """The given frame indices, in that order, as a new Motion."""
        idx = np.asarray(indices, dtype=np.int64)
        return self.replace(translations=self.translations[idx], rotations=self.rotations[idx])

    # -- kinematics -------------------------------------------------------------------------
    def forward_kinematics(self) -> tuple:
        """World positions ``(F, J, 3)`` and world rotations ``(F, J, 4)`` of every joint
        (new arrays on every call).

        The result is kept on the Motion with a copy of what it was computed from; a later
        call returns copies of it when the translations, rotations and parents are still
        equal to those (arrays edited in place or replaced are seen), else recomputes."""
        parents = self.skeleton.parents
        cached = self.__dict__.get("_fk_cache")
        if cached is not None:
            par, t, q, pos, rot = cached
            if (np.array_equal(par, parents) and t.shape == self.translations.shape and q.shape == self.rotations.shape
                    and np.array_equal(t, self.translations) and np.array_equal(q, self.rotations)):
                return pos.copy(), rot.copy()
        pos, rot = forward_kinematics(parents, self.translations, self.rotations)
        if self.num_frames >= _JOINT_MAJOR_FRAMES:
            self.__dict__["_fk_cache"] = (parents.copy(), self.translations.copy(), self.rotations.copy(), pos, rot)
            return pos.copy(), rot.copy()
        return pos, rot

    def world_positions(self) -> np.ndarray:
        """World positions ``(F, J, 3)`` of every joint on every frame."""
        return self.forward_kinematics()[0]

    def world_rotations(self) -> np.ndarray:
        return self.forward_kinematics()[1]

    def end_site_positions(self, world=None) -> np.ndarray:
        """World positions ``(F, J, 3)`` of each joint's End Site (NaN where none)."""
        p, g = world if world is not None else self.forward_kinematics()
        return p + quat.rotate(g, self.skeleton.end_sites[None])

    def hips_index(self) -> int:
        """The joint that carries the character's root motion.

        Joint 0 unless it never moves and a descendant's translation does (the Bandai
        Namco files keep a still ``joint_Root`` above a moving ``Hips``); "never moves"
        allows single-precision noise (1e-6 of the largest translation).
        """
        t = self.translations
        # still within single precision (a still root read back from Blender's float keys)
        tol = max(1e-9, 1e-6 * float(np.abs(t).max(initial=0.0)))
        for j in range(len(self.skeleton)):
            if not self.skeleton.position_channels[j]:
                continue
            if len(t) > 1 and np.ptp(t[:, j], axis=0).max() > tol:
                return j
        return 0

    def root_positions(self, world=None) -> np.ndarray:
        """World position ``(F, 3)`` of the root-motion joint (see ``hips_index``)."""
        p = world[0] if world is not None else self.world_positions()
        return p[:, self.hips_index()]

    def figure_height(self) -> float:
        """Rest-pose extent of the figure below the root-motion joint, in the motion's unit
        (:func:`painanim.anatomy.figure_height`, where body measures are defined)."""
        from .anatomy import figure_height  # anatomy imports this module

        return figure_height(self)


_LEVELS: dict = {}


def _levels(parents: np.ndarray) -> list:
    """Joints grouped by depth below the root (parents first): ``[(joints, their parents)]``."""
    key = parents.tobytes()
    out = _LEVELS.get(key)
    if out is None:
        depth = np.zeros(len(parents), dtype=np.int64)
        for j in range(len(parents)):
            if parents[j] >= 0:
                depth[j] = depth[parents[j]] + 1
        out = [(np.nonzero(depth == d)[0], parents[depth == d]) for d in range(1, int(depth.max()) + 1)]
        if len(_LEVELS) > 256:
            _LEVELS.clear()
        _LEVELS[key] = out
    return out


# From this many frames on, forward kinematics runs joint by joint on joint-major copies
# (each joint's components contiguous over frames); up to _SCALAR_FRAMES frames, in
# Python floats (a few numbers per joint: array calls would cost more than the sums);
# in between, level by level.
_JOINT_MAJOR_FRAMES = 128
_SCALAR_FRAMES = 8


def forward_kinematics(parents: np.ndarray, translations: np.ndarray, rotations: np.ndarray) -> tuple:
    """World positions and rotations from local translations and rotations.

    ``parents (J,)`` with parents before children; ``translations (F, J, 3)`` (or a
    shape that broadcasts to it); ``rotations (F, J, 4)``.  Returns ``(positions (F, J, 3),
    rotations (F, J, 4))``, new C-contiguous arrays.  Clips of a few frames are done in
    Python floats, short ones one level of the hierarchy at a time (all joints of one
    depth together), long ones one joint at a time on joint-major copies: whichever is
    fastest for the size.  All compute every number with the same operations in the
    same order (:func:`quat.rotate`, :func:`quat.mul`), so their results are identical
    to the bit.
    """
    parents = np.asarray(parents, dtype=np.int64)
    rotations = np.asarray(rotations, dtype=float)
    translations = np.asarray(translations, dtype=float)
    F, J = rotations.shape[:2]
    if F >= _JOINT_MAJOR_FRAMES:
        return _fk_joint_major(parents, np.broadcast_to(translations, (F, J, 3)), rotations)
    if F <= _SCALAR_FRAMES:
        return _fk_scalar(parents, np.broadcast_to(translations, (F, J, 3)), rotations)
    pos = np.empty((F, J, 3))
    rot = np.empty((F, J, 4))
    roots = parents < 0
    pos[:, roots] = translations[:, roots]
    rot[:, roots] = rotations[:, roots]
    for joints, par in _levels(parents):
        prot = rot[:, par]
        pos[:, joints] = pos[:, par] + quat.rotate(prot, translations[:, joints])
        rot[:, joints] = quat.mul(prot, rotations[:, joints])
    return pos, rot


def _child(parent_pos, parent_rot, t, q) -> tuple:
    """A child joint's world position and rotation from its parent's and its own local
    ``t``, ``q``: the formulas of :func:`quat.rotate` and :func:`quat.mul` term for term,
    on Python floats or numpy arrays alike (the same IEEE operations in the same order)."""
    w, x, y, z = parent_rot
    vx, vy, vz = t
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    px, py, pz = parent_pos
    pos = (px + (vx + w * tx + (y * tz - z * ty)), py + (vy + w * ty + (z * tx - x * tz)),
           pz + (vz + w * tz + (x * ty - y * tx)))
    bw, bx, by, bz = q
    rot = (w * bw - x * bx - y * by - z * bz, w * bx + x * bw + y * bz - z * by,
           w * by - x * bz + y * bw + z * bx, w * bz + x * by - y * bx + z * bw)
    return pos, rot


def _fk_scalar(parents: np.ndarray, translations: np.ndarray, rotations: np.ndarray) -> tuple:
    """:func:`forward_kinematics` of a few frames in Python floats (IEEE doubles, as
    numpy's), joint by joint through :func:`_child`."""
    F, J = rotations.shape[:2]
    par = parents.tolist()
    out_pos, out_rot = [], []
    for t, q in zip(translations.tolist(), rotations.tolist()):
        pos, rot = [None] * J, [None] * J
        for j in range(J):
            p = par[j]
            if p < 0:
                pos[j], rot[j] = t[j], q[j]
            else:
                pos[j], rot[j] = _child(pos[p], rot[p], t[j], q[j])
        out_pos.append(pos)
        out_rot.append(rot)
    return (np.array(out_pos, dtype=float).reshape(F, J, 3), np.array(out_rot, dtype=float).reshape(F, J, 4))


def _fk_joint_major(parents: np.ndarray, translations: np.ndarray, rotations: np.ndarray) -> tuple:
    """:func:`forward_kinematics` one joint at a time on ``(J, C, F)`` copies, each
    joint's components contiguous over frames, through :func:`_child`."""
    F, J = rotations.shape[:2]
    T = np.ascontiguousarray(translations.transpose(1, 2, 0))
    R = np.ascontiguousarray(rotations.transpose(1, 2, 0))
    pos = np.empty((J, 3, F))
    rot = np.empty((J, 4, F))
    for j in range(J):
        p = parents[j]
        if p < 0:
            pos[j] = T[j]
            rot[j] = R[j]
        else:
            cp, cr = _child(pos[p], rot[p], T[j], R[j])
            pos[j] = cp
            rot[j] = cr
    return np.ascontiguousarray(pos.transpose(2, 0, 1)), np.ascontiguousarray(rot.transpose(2, 0, 1))


def concat(parts, template: Motion = None, **labels) -> Motion:
    """The frames of ``parts`` (Motions on one skeleton) one after another, as a new Motion.

    Skeleton, fps, axes and warnings come from ``template`` (default the first part with
    frames); ``labels`` (e.g. ``name=``) replace fields of the result.  Empty parts are
    skipped.  The inputs are not mutated.
    """
    full = [p for p in parts if p.num_frames]
    if not full:
        raise ValueError("concat needs at least one non-empty motion")
    template = template or full[0]
    t = np.concatenate([p.translations for p in full], axis=0)
    q = np.concatenate([p.rotations for p in full], axis=0)
    return template.replace(skeleton=template.skeleton.copy(), translations=t, rotations=q,
                            warnings=list(template.warnings), **labels)


def partial_forward_kinematics(parents: np.ndarray, translations: np.ndarray, rotations: np.ndarray,
                               joints) -> tuple:
    """:func:`forward_kinematics` for ``joints`` and their ancestors only.

    The other joints' entries are NaN, so a caller that reads a joint it did not ask
    for finds out at once.  Same arguments and result shapes otherwise.
    """
    parents = np.asarray(parents, dtype=np.int64)
    need = np.zeros(len(parents), dtype=bool)
    for j in joints:
        j = int(j)
        while j >= 0 and not need[j]:
            need[j] = True
            j = int(parents[j])
    idx = np.nonzero(need)[0]
    remap = np.full(len(parents), -1, dtype=np.int64)
    remap[idx] = np.arange(len(idx))
    sub_parents = np.array([remap[parents[i]] if parents[i] >= 0 else -1 for i in idx], dtype=np.int64)
    p, r = forward_kinematics(sub_parents, translations[:, idx], rotations[:, idx])
    F, J = rotations.shape[:2]
    pos = np.full((F, J, 3), np.nan)
    rot = np.full((F, J, 4), np.nan)
    pos[:, idx] = p
    rot[:, idx] = r
    return pos, rot


def rest_translations(skeleton: Skeleton, num_frames: int) -> np.ndarray:
    """``(F, J, 3)`` filled with the skeleton's rest offsets."""
    return np.broadcast_to(skeleton.offsets, (num_frames, len(skeleton), 3)).copy()


def reorder_joints(motion: Motion, names) -> Motion:
    """The same motion with its joints listed in the order of ``names`` (a new Motion).

    ``names`` must be a permutation of the skeleton's joint names in which parents
    still come before children (e.g. the bone order of an armature).
    """
    skel = motion.skeleton
    names = list(names)
    if names == skel.names:
        return motion
    if sorted(names) != sorted(skel.names):
        raise ValueError("reorder_joints needs the same joint names")
    order = np.array([skel.index(n) for n in names], dtype=np.int64)
    inv = np.empty_like(order)
    inv[order] = np.arange(len(order))
    parents = np.array([inv[skel.parents[i]] if skel.parents[i] >= 0 else -1 for i in order], dtype=np.int64)
    layout = None if skel.channel_layout is None else [list(skel.channel_layout[i]) for i in order]
    new = Skeleton(names, parents, skel.offsets[order], skel.end_sites[order],
                   [skel.rot_orders[i] for i in order], skel.position_channels[order], layout)
    return motion.replace(skeleton=new, translations=motion.translations[:, order],
                          rotations=motion.rotations[:, order])
