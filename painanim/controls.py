"""Posing a control rig: the local transforms of chosen control bones that put them at
given world transforms, through their parents and the constraints between them
(docs/design.md §10, a generated Rigify rig as a target).

A control rig (Rigify's generated rig) does not animate its deforming bones directly:
FK controls hang from mechanism bones that follow other controls through constraints
(the neck's parent turns half with the torso, the head's parent keeps the torso's
orientation, a limb's parent copies the shoulder's transforms).  A control's local
transform (its pose basis) is therefore ``base^-1 W``: the desired armature-space
matrix ``W`` seen from ``base``, where its parent and the constraints have put its rest
in that frame.  :func:`pose_controls` works that out for every frame at once, the
controls in dependency order, with a small evaluator of the constraints such rigs use
between their controls (copy rotation / transforms in world or local space, copy
scale, armature); anything else raises ValueError, so a rig this cannot follow is
refused rather than posed wrongly.

Matrices are ``(4, 4)`` armature-space transforms for column vectors (Blender's
``matrix_local`` / ``PoseBone.matrix``), frames along the first axis.  Scale is taken
as 1 throughout (no stretching): a copy-scale constraint changes nothing.  Nothing here
imports Blender, and nothing mutates its inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import quat

SUPPORTED = ("COPY_ROTATION", "COPY_TRANSFORMS", "COPY_SCALE", "ARMATURE")


@dataclass(frozen=True)
class Constraint:
    """One constraint on a bone: ``kind`` (a Blender constraint type of :data:`SUPPORTED`),
    ``targets`` ``((bone index, weight), ...)`` (one target of weight 1 except for
    ARMATURE), ``influence`` (as evaluated, drivers applied) and ``space`` ("WORLD" or
    "LOCAL", owner and target alike)."""

    kind: str
    targets: tuple
    influence: float = 1.0
    space: str = "WORLD"


@dataclass(frozen=True)
class ControlBone:
    """A bone of the rig: ``name``, ``parent`` index (-1 for none), ``rest`` (4, 4)
    armature-space rest matrix and its ``constraints`` in evaluation order."""

    name: str
    parent: int
    rest: np.ndarray
    constraints: tuple = ()


def dependency_order(bones) -> list:
    """Bone indices with each bone after its parent and its constraints' targets.
    Raises ValueError naming a bone on a dependency cycle."""
    state = [0] * len(bones)    # 0 new, 1 on the stack, 2 done
    order = []
    for start in range(len(bones)):
        stack = [(start, False)]
        while stack:
            i, leaving = stack.pop()
            if leaving:
                state[i] = 2
                order.append(i)
                continue
            if state[i] == 2:
                continue
            if state[i] == 1:
                raise ValueError(f"bone {bones[i].name!r} depends on itself through its constraints")
            state[i] = 1
            stack.append((i, True))
            b = bones[i]
            deps = ([b.parent] if b.parent >= 0 else []) + [t for c in b.constraints for t, _ in c.targets]
            for d in deps:
                if state[d] == 1:
                    raise ValueError(f"bone {bones[i].name!r} depends on itself through its constraints")
                if state[d] == 0:
                    stack.append((d, False))
    return order


def blend(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """Rigid transforms ``a`` to ``b`` by ``t`` (rotation slerp, location lerp), as a
    constraint's influence blends its result into the owner's."""
    if t >= 1.0:
        return np.array(b, dtype=float)
    if t <= 0.0:
        return np.array(a, dtype=float)
    qa = quat.from_matrix(a[..., :3, :3])
    qb = quat.from_matrix(b[..., :3, :3])
    out = np.array(a, dtype=float)
    out[..., :3, :3] = quat.to_matrix(quat.slerp(qa, qb, t))
    out[..., :3, 3] = (1.0 - t) * a[..., :3, 3] + t * b[..., :3, 3]
    return out


def rigid_inverse(m: np.ndarray) -> np.ndarray:
    """Inverse of rigid transforms ``(..., 4, 4)`` (rotation and translation only):
    ``[R^T, -R^T t]``, far quicker than a general inverse for many small matrices."""
    m = np.asarray(m, dtype=float)
    out = np.zeros(m.shape)
    rt = np.swapaxes(m[..., :3, :3], -1, -2)
    out[..., :3, :3] = rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", rt, m[..., :3, 3])
    out[..., 3, 3] = 1.0
    return out


def _orthonormal(m: np.ndarray) -> np.ndarray:
    return quat.to_matrix(quat.from_matrix(m[..., :3, :3]))


def _apply(c: Constraint, owner: str, W: np.ndarray, base: np.ndarray, worlds: dict, bases: dict,
           rests: dict) -> np.ndarray:
    """The owner's matrix after constraint ``c`` (see :func:`pose_controls`): ``base`` is
    where its parent put it, ``worlds``/``bases``/``rests`` the bones evaluated so far."""
    if c.kind not in SUPPORTED or c.space not in ("WORLD", "LOCAL"):
        raise ValueError(f"bone {owner!r}: a {c.kind} constraint in {c.space} space is not supported")
    if c.kind == "COPY_SCALE" or c.influence <= 0.0:
        return W
    if c.kind == "ARMATURE":
        if c.space != "WORLD":
            raise ValueError(f"bone {owner!r}: an ARMATURE constraint in {c.space} space is not supported")
        moved = sum(w * (worlds[t] @ rigid_inverse(rests[t])) for t, w in c.targets)
        return blend(W, moved @ W, c.influence)
    (t, _), = c.targets
    if c.space == "LOCAL":
        if c.kind != "COPY_TRANSFORMS":
            raise ValueError(f"bone {owner!r}: a {c.kind} constraint in LOCAL space is not supported")
        own, theirs = rigid_inverse(base) @ W, rigid_inverse(bases[t]) @ worlds[t]
        return base @ blend(own, theirs, c.influence)
    if c.kind == "COPY_TRANSFORMS":
        return blend(W, worlds[t], c.influence)
    out = np.array(W, dtype=float)
    out[..., :3, :3] = _orthonormal(worlds[t])
    return blend(W, out, c.influence)


def pose_controls(bones, desired: dict, num_frames: int, *, given: dict = None) -> tuple:
    """The pose bases ``{index: (F, 4, 4)}`` of the bones in ``desired`` that put each at
    its desired armature-space matrix ``desired[index] (F, 4, 4)``, and every bone's
    resulting matrix ``{index: (F, 4, 4)}``.

    ``bones`` is the part of the rig that matters (the controls, their parents and the
    constraints' targets, recursively), as :class:`ControlBone`; bones not in
    ``desired`` keep an identity basis.  A bone is placed by its parent
    (``W_parent R_parent^-1 R``, full inheritance) or its rest, then its constraints act
    in order; a desired bone must have none (it is the user's control).  Raises
    ValueError for an unsupported constraint or a constrained control.  ``given`` maps
    bones to bases ``(F, 4, 4)`` they have (keyed controls read back): the forward
    evaluation, whose matrices are the second result.
    """
    given = given or {}
    worlds, bases, rests, out = {}, {}, {}, {}
    for i in dependency_order(bones):
        b = bones[i]
        rest = rests[i] = np.asarray(b.rest, dtype=float)
        if b.parent >= 0:
            p = bones[b.parent]
            base = worlds[b.parent] @ (rigid_inverse(np.asarray(p.rest, dtype=float)) @ rest)
        else:
            base = np.broadcast_to(rest, (num_frames, 4, 4)).copy()
        bases[i] = base
        if i in desired or i in given:
            if any(c.kind != "COPY_SCALE" and c.influence > 0.0 for c in b.constraints):
                raise ValueError(f"control {b.name!r} has constraints of its own; it cannot be keyed")
            if i in given:
                out[i] = np.asarray(given[i], dtype=float)
                worlds[i] = base @ out[i]
            else:
                worlds[i] = np.asarray(desired[i], dtype=float)
                out[i] = rigid_inverse(base) @ worlds[i]
            continue
        W = base
        for c in b.constraints:
            W = _apply(c, b.name, W, base, worlds, bases, rests)
        worlds[i] = W
    return out, worlds


def bone_matrices(positions: np.ndarray, rotations: np.ndarray, rest_q: np.ndarray) -> np.ndarray:
    """Armature-space bone matrices ``(F, J, 4, 4)`` of a core pose: world rotations
    ``(F, J, 4)`` (all-identity rest) times the bones' rest orientations ``rest_q (J, 4)``,
    heads at ``positions (F, J, 3)``."""
    F, J = positions.shape[:2]
    out = np.zeros((F, J, 4, 4))
    out[..., :3, :3] = quat.to_matrix(quat.mul(rotations, np.broadcast_to(rest_q, rotations.shape)))
    out[..., :3, 3] = positions
    out[..., 3, 3] = 1.0
    return out


def follow(driven: np.ndarray, driven_rest: np.ndarray, control_rest: np.ndarray) -> np.ndarray:
    """The control's matrices ``(F, 4, 4)`` that carry a bone rigidly attached to it (rest
    ``driven_rest``) to ``driven (F, 4, 4)``: ``driven driven_rest^-1 control_rest``."""
    return np.asarray(driven, dtype=float) @ (rigid_inverse(driven_rest) @ np.asarray(control_rest, dtype=float))


def local_motion(worlds: np.ndarray, rest_q: np.ndarray, parents: np.ndarray) -> tuple:
    """A core pose from armature-space bone matrices ``(F, J, 4, 4)`` (rest orientations
    ``rest_q (J, 4)``, ``parents (J,)`` with parents first): world rotations
    ``R B^-1`` made local to their parents; returns ``(rotations (F, J, 4), root
    positions (F, 3))``."""
    G = quat.normalize(quat.mul(quat.from_matrix(worlds[..., :3, :3]), quat.conjugate(rest_q)[None]))
    local = G.copy()
    child = np.nonzero(parents >= 0)[0]
    local[:, child] = quat.mul(quat.conjugate(G[:, parents[child]]), G[:, child])
    return pose_continuous(local), worlds[:, 0, :3, 3].copy()


def pose_continuous(q: np.ndarray) -> np.ndarray:
    """``q (F, J, 4)`` with signs flipped along frames so consecutive ones agree."""
    d = np.sum(q[1:] * q[:-1], axis=-1)
    flips = np.cumsum(d < 0.0, axis=0) % 2 == 1
    q = q.copy()
    q[1:][flips] *= -1.0
    return q


def straighten(motion, a: int, b: int, c: int):
    """``motion`` with the two-bone chain ``a`` -> ``b`` -> ``c`` (``b`` the only joint
    between) made straight as at rest: ``b`` keeps no turn of its own, ``a`` turns by the
    least rotation that aims the chain at ``c`` again, and ``c`` keeps its world
    rotation.  The position of ``c`` moves only by the change in the chain's length
    (millimetres on a neck).  Rigify's neck is such a chain: its middle joint stays on
    the line from the neck's base to the head.  A new Motion; ``motion`` is not changed.
    """
    sk = motion.skeleton
    pos, G = motion.forward_kinematics()
    o = sk.offsets[b] + sk.offsets[c]
    u = quat.rotate(G[:, a], np.broadcast_to(o, G[:, a].shape[:-1] + (3,)))
    fix = quat.between(u, pos[:, c] - pos[:, a])
    Ga = quat.normalize(quat.mul(fix, G[:, a]))
    rot = motion.rotations.copy()
    pa = sk.parents[a]
    rot[:, a] = Ga if pa < 0 else quat.mul(quat.conjugate(G[:, pa]), Ga)
    rot[:, b] = quat.identity((motion.num_frames,))
    rot[:, c] = quat.normalize(quat.mul(quat.conjugate(Ga), G[:, c]))
    if pa >= 0:
        rot[:, a] = quat.normalize(rot[:, a])
    return motion.replace(rotations=rot)
