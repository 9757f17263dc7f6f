"""Bone roles: which joint of a skeleton is the pelvis, the left thigh, the head ...

Real clips never share a skeleton (CMU, Bandai Namco, Motion Analysis, Mixamo, Rigify,
LaFAN1 ...), yet partial blending (paper §6.3: "lower" and "upper" body, the waving arm)
and the hand-to-impact constraint (§7: head, right hand) need to find the same body parts
on any of them.  This module names those parts once (``ROLES``) and finds them:

* rig maps are data, one JSON file per rig family in ``painanim/rigmaps/``: for every
  role, the joint names that family uses, tried in order.  Names are compared without
  case, namespaces (``mixamorig:Hips``, ``Armature|Hips``) or separators, and with
  optional family prefixes (``DEF-``, ``mixamorig1_``);
* a generic fallback guesses from the hierarchy (the pelvis is where the legs and the
  spine branch, the chest where the arms and the neck branch, limb segments from their
  lengths) and from common words (left/right, L/R, ``_l``, ``.L``; twist, roll and end
  markers are never given a role); sides come from the names, else from the rest pose;
* :func:`detect` picks the map that covers the most roles, fills gaps from the generic
  guess, and applies the user's per-role overrides;
* :func:`body_regions` turns roles into the per-joint 0/1 weights the partial blend uses
  ("lower" = root, pelvis and legs; "upper" = everything else; arms; legs; head ...).

Nothing here mutates its inputs.
"""

from __future__ import annotations

import dataclasses
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .motion import Skeleton

SIDES = ("l", "r")
_CENTRE = ("pelvis", "spine_lower", "spine_mid", "chest", "neck", "head")
_ARM = ("clavicle", "upper_arm", "forearm", "hand")
_LEG = ("thigh", "shin", "foot", "toe")

ROLES = _CENTRE + tuple(f"{p}_{s}" for s in SIDES for p in _ARM) + tuple(f"{p}_{s}" for s in SIDES for p in _LEG)
"""Every role name, centre line first, then the arms, then the legs."""

CORE_ROLES = ("pelvis", "chest", "head") + tuple(
    f"{p}_{s}" for s in SIDES for p in ("upper_arm", "forearm", "hand", "thigh", "shin", "foot"))
"""Roles every humanoid rig has; a detection missing one of them lists it in ``RoleMap.missing``."""

ROLE_PARENT = {
    "pelvis": None, "spine_lower": "pelvis", "spine_mid": "spine_lower", "chest": "spine_mid",
    "neck": "chest", "head": "neck",
    **{f"clavicle_{s}": "chest" for s in SIDES}, **{f"upper_arm_{s}": f"clavicle_{s}" for s in SIDES},
    **{f"forearm_{s}": f"upper_arm_{s}" for s in SIDES}, **{f"hand_{s}": f"forearm_{s}" for s in SIDES},
    **{f"thigh_{s}": "pelvis" for s in SIDES}, **{f"shin_{s}": f"thigh_{s}" for s in SIDES},
    **{f"foot_{s}": f"shin_{s}" for s in SIDES}, **{f"toe_{s}": f"foot_{s}" for s in SIDES},
}
"""The role one step up the body from each role (a role's joint lies below its parent role's joint)."""

REGION_NAMES = ("whole", "lower", "upper", "left_arm", "right_arm", "left_leg", "right_leg", "head_neck", "spine")

MAX_MISSING_FOR_MAP = 3
"""A rig map missing more core roles than this gives way to the generic guess."""

RIGMAP_DIR = Path(__file__).resolve().with_name("rigmaps")

# Words that mark a joint as a helper rather than a body segment: never given a role by
# the generic guess (a Mixamo "HeadTop_End" is not the head, a "ForeArmRoll" not the forearm).
_HELPER_WORDS = {"twist", "roll", "end", "nub", "tip", "site", "null", "helper", "ik", "fk", "pole",
                 "target", "ctrl", "control", "mch", "org", "effector", "dummy"}
_LEFT_WORDS = {"left", "l", "lft", "lt"}
_RIGHT_WORDS = {"right", "r", "rgt", "rt"}
_HEAD_WORDS = {"head", "skull", "cranium"}
_NECK_WORDS = {"neck", "cervical"}
# Limb words, by role kind.  "shoulder", "hip" and "leg" mean different segments in
# different rigs (CMU's LeftShoulder is Mixamo's LeftArm), so they are not listed: the
# structure decides those.
_LIMB_WORDS = {
    "clavicle": {"clavicle", "collar", "collarbone", "clav"},
    "upper_arm": {"upperarm", "uparm", "humerus", "bicep", "arm"},
    "forearm": {"forearm", "lowerarm", "loarm", "elbow", "radius", "ulna"},
    "hand": {"hand", "wrist", "palm"},
    "thigh": {"thigh", "upleg", "upperleg", "femur"},
    "shin": {"shin", "calf", "knee", "lowerleg", "loleg", "tibia", "crus"},
    "foot": {"foot", "ankle"},
    "toe": {"toe", "toes", "toebase", "ball"},
}


def normalize_name(name: str) -> str:
    """The comparison key of a joint name: no namespace, no separators, lower case.

    ``"mixamorig:LeftUpLeg"`` and ``"Armature|LeftUpLeg"`` give ``"leftupleg"``;
    ``"DEF-upper_arm.L.001"`` gives ``"defupperarml001"``.
    """
    base = re.split(r"[:|]", str(name))[-1]
    return re.sub(r"[\s_\-.]+", "", base).lower()


def name_tokens(name: str) -> list:
    """Lower-case words of a joint name, split at separators, camelCase and digits."""
    base = re.split(r"[:|]", str(name))[-1]
    parts = re.findall(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+|\d+", base)
    return [p.lower() for p in parts]


def name_side(name: str) -> int:
    """+1 if the name says left, -1 if it says right, 0 if it says neither."""
    toks = name_tokens(name)
    left = right = False
    for t in toks:
        if t in _LEFT_WORDS or (t.startswith("left") and len(t) > 4):
            left = True
        elif t in _RIGHT_WORDS or (t.startswith("right") and len(t) > 5):
            right = True
        elif len(t) > 2 and t[0] in "lr" and _is_body_word(t[1:]):
            # CMU "lhand", "rfemur": a one-letter side glued to a body word
            left, right = left or t[0] == "l", right or t[0] == "r"
    if left == right:
        return 0
    return 1 if left else -1


def _is_body_word(word: str) -> bool:
    return any(word in ws for ws in _LIMB_WORDS.values()) or word in {
        "hip", "hipjoint", "shoulder", "leg", "clavicle", "humerus", "radius", "wrist", "femur", "tibia",
        "foot", "toes", "hand", "fingers", "thumb"}


def _plain_words(name: str) -> list:
    """Tokens without side words and numbers."""
    return [t for t in name_tokens(name) if t not in _LEFT_WORDS and t not in _RIGHT_WORDS and not t.isdigit()]


def is_helper_name(name: str) -> bool:
    """Whether a name marks a helper (twist, roll, end marker, IK target ...) rather than a segment."""
    return any(t in _HELPER_WORDS for t in name_tokens(name))


# -- the result -----------------------------------------------------------------------------------------
@dataclass
class RoleMap:
    """Which joint plays which role on one skeleton.

    rig       the rig map that matched ("cmu", "bandai", "assimp", "mixamo", "rigify",
              "lafan1", "games105", "100style", "character_creator") or "generic"
    roles     role -> joint name, only for the roles found
    unmapped  joint names without a role, in skeleton order
    variant   the naming variant inside the rig family (e.g. "cgspeed-3dsmax")
    guessed   roles the generic guess filled in (empty when the map covered everything)
    overridden  roles set by the caller's overrides
    """

    rig: str
    roles: dict
    unmapped: list
    variant: str = ""
    guessed: list = field(default_factory=list)
    overridden: list = field(default_factory=list)

    def joint_of(self, role: str):
        """The joint name playing ``role``, or None.  ValueError for an unknown role."""
        _check_role(role)
        return self.roles.get(role)

    def index(self, role: str, skeleton: Skeleton):
        """The joint index of ``role`` in ``skeleton``, or None when the role is not mapped."""
        name = self.joint_of(role)
        return None if name is None else skeleton.index(name)

    def role_of(self, joint_name: str):
        """The role of a joint, or None."""
        for r, n in self.roles.items():
            if n == joint_name:
                return r
        return None

    @property
    def missing(self) -> list:
        """Core roles (``CORE_ROLES``) with no joint."""
        return [r for r in CORE_ROLES if r not in self.roles]

    def indices(self, skeleton: Skeleton) -> dict:
        """role -> joint index for every mapped role."""
        return {r: skeleton.index(n) for r, n in self.roles.items()}


def _check_role(role: str):
    if role not in ROLE_PARENT:
        raise ValueError(f"unknown role {role!r}; roles are {', '.join(ROLES)}")


# -- rig maps ---------------------------------------------------------------------------------------------
_MAP_CACHE = None
_EXTRA_DIRS = []


def add_rigmap_dir(path) -> None:
    """Read rig maps from the folder ``path`` too (the maps a user saved; files there that
    cannot be read are skipped).  A map marked ``"user": true`` whose every bone is on a
    skeleton is that skeleton's map, before any shipped one.  Forgets the maps and
    detections read so far (call it again after writing a map there)."""
    global _MAP_CACHE
    if Path(path) not in _EXTRA_DIRS:
        _EXTRA_DIRS.append(Path(path))
    _MAP_CACHE = None
    _DETECT_CACHE.clear()
    _DERIVED.clear()


def rig_maps() -> list:
    """The rig maps from ``painanim/rigmaps/*.json``, in priority order (read once, then cached).

    Each is a dict with ``rig``, ``title``, ``priority``, ``prefixes`` (regular
    expressions for optional name prefixes, applied to normalized names, most preferred
    first) and ``variants`` (each ``{"name", "roles": {role: [joint names]}}``).
    """
    global _MAP_CACHE
    if _MAP_CACHE is None:
        maps = []
        for path in sorted(RIGMAP_DIR.glob("*.json")) + [p for d in _EXTRA_DIRS for p in sorted(d.glob("*.json"))]:
            try:
                data = json.loads(path.read_text(encoding="utf-8"))
                for v in data["variants"]:
                    for role in v["roles"]:
                        _check_role(role)
                data["_compiled"] = [re.compile(p.lower()) for p in data.get("prefixes", [])]
            except (OSError, ValueError, KeyError, TypeError, re.error):
                if path.parent == RIGMAP_DIR:
                    raise
                continue
            maps.append(data)
        maps.sort(key=lambda d: (d.get("priority", 1000), d["rig"]))
        _MAP_CACHE = maps
    return _MAP_CACHE


def _name_keys(names: list, prefixes: list) -> dict:
    """key -> (rank, joint index): each joint under its normalized name and, for every
    optional prefix it starts with, under the name without it.  Lower rank wins; a
    prefix listed by the map is preferred to the bare name (Rigify's DEF- bones over
    same-named control bones)."""
    keys = {}
    bare_rank = len(prefixes)
    for j, name in enumerate(names):
        k = normalize_name(name)
        cands = [(bare_rank, k)]
        for i, rx in enumerate(prefixes):
            m = rx.match(k)
            if m and m.end() > 0 and m.end() < len(k):
                cands.append((i, k[m.end():]))
        for rank, key in cands:
            if key not in keys or rank < keys[key][0]:
                keys[key] = (rank, j)
    return keys


# Roles are filled core first, so a name listed for two roles (Mixamo's chest falls back
# to Spine1) goes to the more important one.
_FILL_ORDER = tuple(r for r in ROLES if r in CORE_ROLES) + tuple(r for r in ROLES if r not in CORE_ROLES)


def _match_variant(skeleton: Skeleton, variant: dict, prefixes: list) -> tuple:
    keys = _name_keys(skeleton.names, prefixes)
    bare_rank = len(prefixes)
    found, used, prefixed = {}, set(), 0
    for role in _FILL_ORDER:
        for cand in variant["roles"].get(role, ()):
            hit = keys.get(normalize_name(cand))
            if hit is not None and hit[1] not in used:
                found[role] = hit[1]
                used.add(hit[1])
                prefixed += hit[0] < bare_rank
                break
    found = _drop_inconsistent(skeleton, found)
    return found, prefixed


def _role_ancestor(role: str, found: dict):
    r = ROLE_PARENT[role]
    while r is not None and r not in found:
        r = ROLE_PARENT[r]
    return r


def _drop_inconsistent(skeleton: Skeleton, found: dict) -> dict:
    """Drop roles whose joint is not below the joint of the nearest role above them."""
    out = {}
    for role in ROLES:
        if role not in found:
            continue
        up = _role_ancestor(role, out)
        if up is not None:
            chain = skeleton.chain(found[role])
            if out[up] not in chain[:-1]:
                continue
        out[role] = found[role]
    return out


# -- generic guess --------------------------------------------------------------------------------------------
class _Shape:
    """Rest-pose geometry of a skeleton that the structural guess needs."""

    def __init__(self, skeleton: Skeleton):
        s = skeleton
        self.skel = s
        J = len(s)
        self.children = [[] for _ in range(J)]
        for j in range(1, J):
            self.children[int(s.parents[j])].append(j)
        self.rest = s.rest_positions()
        self.seg = np.linalg.norm(s.offsets, axis=1)
        self.seg[0] = 0.0
        ends = np.nan_to_num(s.end_sites, nan=0.0)
        self.end_len = np.linalg.norm(ends, axis=1)
        self.helper = [is_helper_name(n) for n in s.names]
        # reach: the longest path from a joint down to a tip of its subtree
        reach = self.end_len.copy()
        for j in range(J - 1, 0, -1):
            p = int(s.parents[j])
            reach[p] = max(reach[p], self.seg[j] + reach[j])
        self.reach = reach
        body = np.array([not h for h in self.helper])
        for j in range(J - 1, 0, -1):
            body[int(s.parents[j])] |= body[j]
        self.body = body
        # tree diameter: the longest tip-to-tip path (hand to foot, about 2 m on a person)
        best = 0.0
        for j in range(J):
            depths = sorted([self.seg[c] + reach[c] for c in self.children[j]] + [self.end_len[j]], reverse=True)
            best = max(best, sum(depths[:2]))
        self.diameter = best if best > 0 else 1.0
        # A branch counts when it is longer than a hand or the face bones: the neck and
        # head from the chest are about 15 % of the diameter, fingers and toes 5 %.
        self.major_len = 0.07 * self.diameter

    def major(self, j: int) -> list:
        """Children starting a long branch of body joints: a branch made only of helpers
        (Unreal's ik_foot_root, ik_hand_gun) is not a limb; a helper connector above a
        thigh still leads to one."""
        return [c for c in self.children[j] if self.seg[c] + self.reach[c] >= self.major_len and self.body[c]]

    def tips(self, j: int) -> int:
        """Number of major extremities in the subtree of ``j`` (3 for the spine: arms and head)."""
        m = self.major(j)
        return 1 if not m else sum(self.tips(c) for c in m)

    def follow(self, j: int) -> list:
        """The main chain below ``j``: keep taking the child with the longest reach."""
        out = []
        while self.children[j]:
            j = max(self.children[j], key=lambda c: self.seg[c] + self.reach[c])
            out.append(j)
        return out


def _limb_roles(shape: _Shape, chain: list, kinds: tuple, centre: np.ndarray, up: np.ndarray) -> dict:
    """Assign (root, upper, lower, end, tip) roles along a limb chain.

    ``kinds`` is ("clavicle", "upper_arm", "forearm", "hand", None) or (None, "thigh",
    "shin", "foot", "toe").  The upper segment (upper arm, thigh) starts at the first
    joint standing off the body's midline (the line through ``centre`` along ``up``):
    a clavicle or a hip connector starts on it, the shoulder and the hip socket beside
    it.  A joint whose name says "upper arm"/"thigh" wins.  Then come the lower segment,
    the end joint at the wrist/ankle point and the tip joint.  Helper joints (twist,
    roll, end markers) and continuation segments whose name only adds a number to their
    parent's (``thigh.L.001``) are walked over, never assigned.
    """
    names = shape.skel.names
    cand = []
    for j in chain:
        if shape.helper[j]:
            continue
        if cand and re.fullmatch(re.escape(normalize_name(names[cand[-1]])) + r"\d+", normalize_name(names[j])):
            continue
        cand.append(j)
    if not cand:
        return {}
    rest = shape.rest
    seglen = []
    for i, j in enumerate(cand):
        nxt = rest[cand[i + 1]] if i + 1 < len(cand) else rest[j] + np.nan_to_num(shape.skel.end_sites[j])
        seglen.append(float(np.linalg.norm(nxt - rest[j])))
    eps = 1e-6 * shape.diameter
    nonzero = [i for i, L in enumerate(seglen) if L > eps]
    if len(nonzero) < 2:
        return {}
    words = [set(_plain_words(names[j])) | {"".join(_plain_words(names[j]))} for j in cand]
    # "ForeArm" contains "arm": a name that also says the lower segment does not count
    named = [i for i in nonzero[:3] if words[i] & _LIMB_WORDS[kinds[1]] and not words[i] & _LIMB_WORDS[kinds[2]]]
    rel = rest[cand] - centre
    off_mid = np.linalg.norm(rel - np.outer(rel @ up, up), axis=1)
    # shoulder sockets sit ~9 % of the tip-to-tip span off the midline, hip sockets ~4 %
    limit = (0.05 if kinds[0] is not None else 0.025) * shape.diameter
    beside = [i for i in nonzero if off_mid[i] >= limit]
    upper = named[0] if named else (beside[0] if beside else nonzero[0])
    out = {kinds[1]: cand[upper]}
    later = [i for i in nonzero if i > upper]
    if not later:
        return out
    lower = later[0]
    out[kinds[2]] = cand[lower]
    if lower + 1 < len(cand):
        end = lower + 1
        out[kinds[3]] = cand[end]
        if kinds[4] is not None and end + 1 < len(cand):
            out[kinds[4]] = cand[end + 1]
    before = [i for i in nonzero if i < upper]
    if kinds[0] is not None and before:
        out[kinds[0]] = cand[before[-1]]
    return out


def _frame_axes(shape: _Shape, pelvis: int, chest: int, feet: list) -> tuple:
    """(up, left) unit vectors of the rest pose, for telling sides apart by geometry."""
    rest = shape.rest
    up = rest[chest] - rest[pelvis]
    up = up / max(np.linalg.norm(up), 1e-12)
    fwd = np.zeros(3)
    for f in feet:
        kids = shape.children[f]
        tip = rest[kids[0]] if kids else rest[f] + np.nan_to_num(shape.skel.end_sites[f])
        fwd += tip - rest[f]
    fwd -= up * (fwd @ up)
    if np.linalg.norm(fwd) < 1e-9:
        # no feet to look at: assume the BVH habit (facing +Z when Y is up, -Y when Z is up)
        ax = int(np.argmax(np.abs(up)))
        fwd = np.array([0.0, -1.0, 0.0]) if ax == 2 else np.array([0.0, 0.0, 1.0])
        fwd -= up * (fwd @ up)
    fwd /= max(np.linalg.norm(fwd), 1e-12)
    left = np.cross(up, fwd)
    return up, left


def _assign_sides(shape: _Shape, a: int, b: int, left: np.ndarray) -> tuple:
    """(left_branch, right_branch) of two branches, by their names or else by geometry."""
    names = shape.skel.names

    def vote(j):
        return sum(name_side(names[k]) for k in shape.skel.descendants(j)[:6])

    va, vb = vote(a), vote(b)
    if va > 0 > vb:
        return a, b
    if vb > 0 > va:
        return b, a
    # geometry: the branch whose joints lie further along the figure's left axis
    pa = shape.rest[shape.skel.descendants(a)].mean(axis=0)
    pb = shape.rest[shape.skel.descendants(b)].mean(axis=0)
    return (a, b) if (pa - pb) @ left >= 0 else (b, a)


def _pelvis_spine_legs(shape) -> tuple:
    """``(pelvis, spine branch, leg branches)``; None when nothing branches."""
    j = 0
    while len(shape.major(j)) == 1:
        j = shape.major(j)[0]
    if len(shape.major(j)) < 2:
        return None
    pelvis = j
    branches = shape.major(pelvis)
    spine = max(branches, key=lambda c: (shape.tips(c), shape.reach[c]))
    legs = sorted([c for c in branches if c != spine], key=lambda c: -shape.reach[c])
    if len(legs) == 1:
        # legs hang from their own hip joint below the pelvis
        k = legs[0]
        while len(shape.major(k)) == 1:
            k = shape.major(k)[0]
        legs = sorted(shape.major(k), key=lambda c: -shape.reach[c])
    return pelvis, spine, legs[:2]


def _chest_path(shape, spine: int) -> list:
    """The joints up the spine to the chest (the last one), where it branches."""
    k = spine
    path = [k]
    while len(shape.major(k)) == 1:
        k = shape.major(k)[0]
        path.append(k)
    return path


def _arms_and_neck(shape, skeleton: Skeleton, chest: int) -> tuple:
    """``(arm branches, neck branch or None)``; None when the chest has under two branches."""
    arms = shape.major(chest)
    if len(arms) >= 3:
        top = sorted(arms, key=lambda c: -shape.reach[c])[:3]
        named = [c for c in top if any(set(_plain_words(skeleton.names[d])) & (_HEAD_WORDS | _NECK_WORDS)
                                       for d in shape.skel.descendants(c)[:4])]
        neck_branch = named[0] if len(named) == 1 else min(top, key=lambda c: shape.reach[c])
        return [c for c in top if c != neck_branch], neck_branch
    if len(arms) == 2:
        minor = [c for c in shape.children[chest] if c not in arms]
        return arms, (max(minor, key=lambda c: shape.reach[c]) if minor else None)
    return None


def _spine_roles(shape, path: list) -> dict:
    spine_joints = [p for p in path[:-1] if not shape.helper[p]]
    out = {}
    if spine_joints:
        out["spine_lower"] = spine_joints[0]
        if len(spine_joints) >= 2:
            out["spine_mid"] = spine_joints[max(1, len(spine_joints) // 2)]
    return out


def _head_roles(shape, skeleton: Skeleton, neck_branch: int) -> dict:
    """head (a joint called "head" wins, else the chain's end) and neck along the branch.

    The chain goes on through a helper-named joint when it is the only way to body
    joints (Character Creator's neck is ``NeckTwist01``, ``NeckTwist02``, ``Head``)."""
    chain = [neck_branch]
    k = neck_branch
    while True:
        kids = [c for c in shape.children[k] if not shape.helper[c]]
        if not kids:
            kids = [c for c in shape.children[k] if shape.body[c]]
        if len(kids) != 1:
            break
        k = kids[0]
        chain.append(k)
    heads = [c for c in chain if set(_plain_words(skeleton.names[c])) & _HEAD_WORDS]
    head = heads[0] if heads else chain[-1]
    out = {"head": head}
    necks = [c for c in chain[:chain.index(head)] if shape.seg[c] > 1e-6 * shape.diameter]
    if necks:
        out["neck"] = necks[0]
    return out


def _leg_roles(shape, pelvis: int, chest: int, legs: list) -> tuple:
    """``(roles, up, left)``: the leg segments of both sides and the body's axes."""
    up, left = _frame_axes(shape, pelvis, chest, [])
    centre = shape.rest[pelvis]
    leg_kinds = (None, "thigh", "shin", "foot", "toe")
    out = {}
    if len(legs) == 2:
        # first pass only to find the feet, whose direction tells forward from back
        feet = []
        for root in legs:
            r = _limb_roles(shape, [root] + shape.follow(root), leg_kinds, centre, up)
            feet += [r["foot"]] if "foot" in r else []
        up, left = _frame_axes(shape, pelvis, chest, feet)
        ll, lr = _assign_sides(shape, legs[0], legs[1], left)
        for side, root in (("l", ll), ("r", lr)):
            for kind, jj in _limb_roles(shape, [root] + shape.follow(root), leg_kinds, centre, up).items():
                out[f"{kind}_{side}"] = jj
    return out, up, left


def _arm_roles(shape, chest: int, arms: list, up, left) -> dict:
    out = {}
    if len(arms) == 2:
        al, ar = _assign_sides(shape, arms[0], arms[1], left)
        for side, root in (("l", al), ("r", ar)):
            chain = [root] + shape.follow(root)
            found = _limb_roles(shape, chain, ("clavicle", "upper_arm", "forearm", "hand", None), shape.rest[chest], up)
            for kind, jj in found.items():
                out[f"{kind}_{side}"] = jj
    return out


def guess_roles(skeleton: Skeleton) -> dict:
    """Roles guessed from the hierarchy, the rest pose and common words: role -> index.

    The pelvis is the first joint from the root with two or more long branches (the
    legs and the spine; the spine is the branch holding the most extremities); the chest
    is the first joint up the spine where the arms and the neck branch (the neck-and-head
    branch is the shortest of the three).  Spine joints between them become
    spine_lower/spine_mid; the neck chain gives neck and head (a joint called "head"
    wins); limb segments come from :func:`_limb_roles`.  Left and right come from the
    names, else from the rest pose (left = up x forward, forward from the feet).
    Returns the roles it could place; never raises for odd skeletons.
    """
    shape = _Shape(skeleton)
    found = _pelvis_spine_legs(shape)
    if found is None:
        return {}
    pelvis, spine, legs = found
    path = _chest_path(shape, spine)
    chest = path[-1]
    upper = _arms_and_neck(shape, skeleton, chest)
    if upper is None:
        return {"pelvis": pelvis}
    arms, neck_branch = upper
    out = {"pelvis": pelvis, "chest": chest}
    out.update(_spine_roles(shape, path))
    if neck_branch is not None:
        out.update(_head_roles(shape, skeleton, neck_branch))
    leg_roles, up, left = _leg_roles(shape, pelvis, chest, legs)
    out.update(leg_roles)
    out.update(_arm_roles(shape, chest, arms, up, left))
    # one joint, one role
    seen, clean = set(), {}
    for r in ROLES:
        if r in out and out[r] not in seen and 0 <= out[r] < len(skeleton):
            clean[r] = out[r]
            seen.add(out[r])
    return _drop_inconsistent(skeleton, clean)


# -- detection ---------------------------------------------------------------------------------------------
_DETECT_CACHE: dict = {}
_DETECT_CACHE_SIZE = 64


def skeleton_key(skeleton: Skeleton, decimals: int = 9) -> tuple:
    """What a result computed from ``skeleton``'s rest alone depends on (names, parents,
    offsets and End Sites, rounded to ``decimals``, exact for None): a key for remembering
    such results."""
    def exact(a):
        return (a if decimals is None else np.round(a, decimals)).tobytes()

    return (tuple(skeleton.names), skeleton.parents.tobytes(), exact(skeleton.offsets), exact(skeleton.end_sites))


_DERIVED: dict = {}


def remembered(kind, skeleton: Skeleton, compute):
    """``compute()``, remembered under ``kind`` (any hashable) and ``skeleton``'s rest
    (:func:`skeleton_key`, exact) until the rig maps change (:func:`add_rigmap_dir`): for measures
    made from the rest and the detected roles alone, which every stage asks for again.
    The result must not be mutated by callers (numbers, tuples)."""
    key = (kind,) + skeleton_key(skeleton, None)
    if key not in _DERIVED:
        if len(_DERIVED) >= 256:
            _DERIVED.clear()
        _DERIVED[key] = compute()
    return _DERIVED[key]


def detect(skeleton: Skeleton, overrides: dict = None) -> RoleMap:
    """Find the role of every joint of ``skeleton`` (see :func:`_detect`).

    Results for a skeleton without overrides are remembered (keyed by names, parents
    and offsets), since every stage of the pipeline asks again; callers get a copy.
    """
    if overrides:
        return _detect(skeleton, overrides)
    key = skeleton_key(skeleton)
    hit = _DETECT_CACHE.get(key)
    if hit is None:
        if len(_DETECT_CACHE) >= _DETECT_CACHE_SIZE:
            _DETECT_CACHE.pop(next(iter(_DETECT_CACHE)))
        hit = _DETECT_CACHE[key] = _detect(skeleton, None)
    # A copy of each container (the roles are names: strings), not a deep copy: asked for
    # on every role lookup, a deep copy cost more than the lookups.
    return dataclasses.replace(hit, roles=dict(hit.roles), unmapped=list(hit.unmapped), guessed=list(hit.guessed),
                               overridden=list(hit.overridden))


def _detect(skeleton: Skeleton, overrides: dict = None) -> RoleMap:
    """Find the role of every joint of ``skeleton``.

    Every rig map variant is tried; the one covering the most core roles wins (then the
    most roles, then the one matched through its own prefix such as ``mixamorig`` or
    ``DEF``, then map priority).  If even the best misses more than
    ``MAX_MISSING_FOR_MAP`` core roles and the generic guess finds more, the guess is
    used instead (rig "generic"); otherwise roles the map lacks are filled from the
    generic guess where that does not clash (listed in ``RoleMap.guessed``).  ``overrides``
    maps role -> joint name (or None to clear a role) and wins over everything; a joint
    name not in the skeleton raises KeyError naming it, an unknown role ValueError.  A joint
    has at most one role: an override takes the joint away from any other role.  Does not
    mutate ``skeleton``.
    """
    best = None
    for m in rig_maps():
        for v in m["variants"]:
            found, prefixed = _match_variant(skeleton, v, m["_compiled"])
            score = (sum(r in found for r in CORE_ROLES), len(found), prefixed, -m.get("priority", 1000))
            if m.get("user") and len(found) == len(v["roles"]):   # a map saved for this very rig
                score = (len(CORE_ROLES) + 1,) + score[1:]
            if best is None or score > best[0]:
                best = (score, m["rig"], v["name"], found)
    generic = guess_roles(skeleton)
    gcore = sum(r in generic for r in CORE_ROLES)
    guessed = []
    # A map missing more than a few core roles matched by accident (Unreal's "hand_l"
    # and "foot_l" read as Bandai's "Hand_L", "Foot_L"): trust the structure then.
    if best is None or (best[0][0] < len(CORE_ROLES) - MAX_MISSING_FOR_MAP and gcore > best[0][0]):
        rig, variant, found = "generic", "generic", dict(generic)
    else:
        rig, variant, found = best[1], best[2], dict(best[3])
        used = set(found.values())
        for role in ROLES:
            if role not in found and role in generic and generic[role] not in used:
                trial = dict(found)
                trial[role] = generic[role]
                if role in _drop_inconsistent(skeleton, trial):
                    found[role] = generic[role]
                    used.add(generic[role])
                    guessed.append(role)
    roles = {r: skeleton.names[found[r]] for r in ROLES if r in found}
    overridden = []
    for role, joint in (overrides or {}).items():
        _check_role(role)
        if joint is None:
            roles.pop(role, None)
        else:
            skeleton.index(joint)  # KeyError naming the joint
            for r in [r for r, n in roles.items() if n == joint]:
                del roles[r]
            roles[role] = joint
        overridden.append(role)
    roles = {r: roles[r] for r in ROLES if r in roles}
    taken = set(roles.values())
    unmapped = [n for n in skeleton.names if n not in taken]
    return RoleMap(rig=rig, roles=roles, unmapped=unmapped, variant=variant,
                   guessed=[g for g in guessed if g in roles and g not in overridden], overridden=overridden)


# -- the body among several roots -------------------------------------------------------------------------
def subtree(skeleton: Skeleton, root: int) -> tuple:
    """``(joints, Skeleton)``: the joint indices of ``root`` and everything below it, and
    those joints as a Skeleton of their own (``root`` its joint 0, with its rest
    position as offset).  Does not mutate ``skeleton``."""
    joints = skeleton.descendants(root)
    remap = {j: i for i, j in enumerate(joints)}
    parents = [remap.get(int(skeleton.parents[j]), -1) for j in joints]
    offsets = skeleton.offsets[joints].copy()
    offsets[0] = skeleton.rest_positions()[root]
    layout = None if skeleton.channel_layout is None else [list(skeleton.channel_layout[j]) for j in joints]
    sub = Skeleton([skeleton.names[j] for j in joints], parents, offsets, skeleton.end_sites[joints].copy(),
                   [skeleton.rot_orders[j] for j in joints], skeleton.position_channels[joints].copy(), layout)
    return joints, sub


def body_hierarchy(skeleton: Skeleton) -> list:
    """The joints of the body: with one root, all of them; with several (a rig whose IK
    targets, props or helpers hang from roots of their own), the root subtree whose
    detected roles (:func:`detect`) cover the most core roles, then the most roles.
    A body is a subtree with a pelvis and both thighs.  Returns sorted joint indices;
    raises ValueError naming the roots when no subtree is a body, or when two have every
    core role (two figures: which one is meant?).  Does not mutate ``skeleton``."""
    roots = [int(r) for r in np.nonzero(skeleton.parents < 0)[0]]
    if len(roots) == 1:
        return list(range(len(skeleton)))
    bodies = []
    for r in roots:
        joints, sub = subtree(skeleton, r)
        found = detect(sub).roles if len(joints) >= 5 else {}
        if all(k in found for k in ("pelvis", "thigh_l", "thigh_r")):
            bodies.append((sum(k in found for k in CORE_ROLES), len(found), joints))
    if not bodies:
        raise ValueError(f"none of its {len(roots)} root bones holds a body (a pelvis with two legs)")
    bodies.sort(key=lambda b: b[:2], reverse=True)
    if len(bodies) > 1 and bodies[1][0] == len(CORE_ROLES):
        names = ", ".join(skeleton.names[b[2][0]] for b in bodies if b[0] == len(CORE_ROLES))
        raise ValueError(f"several of its {len(roots)} root bones hold a whole body ({names}); PainAnim "
                         f"animates one figure")
    return bodies[0][2]


def moving_body(skeleton: Skeleton, motions, rolemap: RoleMap = None, *, atol: float = 1e-6) -> list:
    """The joints that take part in ``motions`` (Motions on ``skeleton``): every joint
    with a role (``rolemap``, default :func:`detect`), every joint whose local rotation
    or translation leaves its rest in any frame of any motion, and their ancestors.

    What is left out are subtrees that only hang at rest from the body, such as a
    meta-rig's 100 face bones and its fingers under clips without them: kept, their
    positions would outweigh the rest of the body in every posture distance (the hurt
    loop's motion graph sums over joints, docs/design.md §5).  Returns sorted joint
    indices, closed under parents; does not mutate its inputs.
    """
    rm = rolemap or detect(skeleton)
    keep = np.zeros(len(skeleton), dtype=bool)
    keep[0] = True
    for name in rm.roles.values():
        keep[skeleton.index(name)] = True
    for m in motions:
        keep[m.hips_index()] = True
        turned = np.abs(np.abs(m.rotations[..., 0]) - 1.0) > atol
        moved = np.abs(m.translations - skeleton.offsets).max(axis=-1) > atol
        keep |= (turned | moved).any(axis=0)
    for j in range(len(skeleton) - 1, 0, -1):
        if keep[j] and skeleton.parents[j] >= 0:
            keep[skeleton.parents[j]] = True
    return [int(j) for j in np.nonzero(keep)[0]]


# -- body regions ------------------------------------------------------------------------------------------
def _branch_root(skeleton: Skeleton, j: int, stop: set) -> int:
    """Climb from ``j`` through unmapped single-child connectors (CMU's LHipJoint) up to,
    not including, a joint in ``stop``."""
    while True:
        p = int(skeleton.parents[j])
        if p < 0 or p in stop or len(skeleton.children(p)) != 1:
            return j
        j = p


def body_regions(skeleton: Skeleton, rolemap: RoleMap = None) -> dict:
    """Per-joint weights ``(J,)`` (0 or 1) for each region in ``REGION_NAMES``.

    ``lower``: the pelvis, every joint above it (Bandai's still joint_Root) and the legs
    with any connectors (CMU's zero-length LHipJoint) or hip helpers hanging from the
    pelvis; ``upper``: everything else (the spine from the pelvis up, chest, neck, head,
    clavicles, arms, hands, fingers).  ``lower`` and ``upper`` partition the joints.
    ``left_arm``/``right_arm``: clavicle to fingertips; ``left_leg``/``right_leg``: hip
    connector to toe tips; ``head_neck``: from the first joint above the chest on the way
    to the neck or head, face bones included; ``spine``: the upper body without arms and
    head.  Uses :func:`detect` when ``rolemap`` is None.  Does not mutate its inputs.
    """
    rm = rolemap if rolemap is not None else detect(skeleton)
    J = len(skeleton)
    idx = {r: skeleton.index(n) for r, n in rm.roles.items()}
    mapped = set(idx.values())

    def subtree(j):
        w = np.zeros(J)
        if j is not None:
            w[skeleton.descendants(j)] = 1.0
        return w

    pelvis = idx.get("pelvis", 0)
    upper_target = next((idx[r] for r in ("spine_lower", "spine_mid", "chest", "neck", "head",
                                          "clavicle_l", "clavicle_r", "upper_arm_l", "upper_arm_r") if r in idx), None)
    upper = np.zeros(J)
    if upper_target is not None:
        chain = skeleton.chain(upper_target)
        if pelvis in chain and chain[-1] != pelvis:
            upper = subtree(chain[chain.index(pelvis) + 1])
    legs = {}
    for side in SIDES:
        top = next((idx[f"{k}_{side}"] for k in _LEG if f"{k}_{side}" in idx), None)
        legs[side] = subtree(None if top is None else _branch_root(skeleton, top, mapped | {pelvis}))
        upper = upper * (1.0 - legs[side])
    lower = 1.0 - upper
    arms = {}
    chest = idx.get("chest")
    for side in SIDES:
        top = next((idx[f"{k}_{side}"] for k in _ARM if f"{k}_{side}" in idx), None)
        stop = mapped | ({chest} if chest is not None else set())
        arms[side] = subtree(None if top is None else _branch_root(skeleton, top, stop)) * upper
    hn_top = idx.get("neck", idx.get("head"))
    head_neck = subtree(None if hn_top is None else _branch_root(skeleton, hn_top, mapped - {hn_top})) * upper
    spine = upper * (1.0 - np.maximum(np.maximum(arms["l"], arms["r"]), head_neck))
    return {
        "whole": np.ones(J), "lower": lower, "upper": upper,
        "left_arm": arms["l"], "right_arm": arms["r"], "left_leg": legs["l"], "right_leg": legs["r"],
        "head_neck": head_neck, "spine": spine,
    }
