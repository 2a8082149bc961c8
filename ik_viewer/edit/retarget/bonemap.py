"""Which source segment each target segment follows: :class:`BoneMap`, its JSON file, :func:`auto_map`.

A bone map file is ``{"map": {"<source bone or joint>": "<target joint or bone>", ...}}``, names as
written in each file. An entry means that the target's segment follows the source's: an ASF
bone's segment runs from its start to its end, a BVH joint's from the joint to its next joint.
The pelvis always maps to the pelvis (added when a map leaves the target's out). A target's ground
root (a root above its pelvis, :func:`~ik_viewer.model.humanoid.find_humanoid`) need not be mapped:
unmapped, it carries the root motion the retarget's ``root_motion`` asks for.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass

from ik_viewer.errors import BoneNameError, IKViewerError, ParseError
from ik_viewer.files import PathLike, open_text_source, write_text_atomic
from ik_viewer.model.humanoid import SIDE_PARTS, SIDES, find_humanoid
from ik_viewer.model.skeleton import Skeleton

#: The largest bone map file read (a map of a few hundred bones is a few kB).
MAX_MAP_BYTES = 1 << 20
#: The target's segments a retarget needs followed: without them its limbs would stand still.
NEEDED_PARTS = ("thigh", "shin", "foot", "upper_arm", "forearm")


@dataclass(frozen=True)
class BoneMap:
    """``pairs``: ``(source bone, target bone)``, names as written, each target bone once."""

    pairs: tuple[tuple[str, str], ...]

    @classmethod
    def of(cls, mapping: Mapping[str, str]) -> BoneMap:
        return cls(tuple((str(s), str(t)) for s, t in mapping.items()))

    def as_dict(self) -> dict[str, str]:
        return dict(self.pairs)

    def save(self, path: PathLike) -> None:
        """Write the map file (atomically, the user's umask)."""
        write_text_atomic(path, json.dumps({"map": self.as_dict()}, indent=2) + "\n")

    @classmethod
    def load(cls, path: PathLike) -> BoneMap:
        """Read a map file; a malformed one is a :class:`~ik_viewer.errors.ParseError` naming it."""
        with open_text_source(path) as f:
            raw = f.read(MAX_MAP_BYTES + 1)
        if len(raw) > MAX_MAP_BYTES:
            raise ParseError(str(path), 1, f"a bone map is at most {MAX_MAP_BYTES} bytes")
        try:
            data = json.loads(raw.decode("utf-8-sig"))
        except UnicodeDecodeError:
            raise ParseError(str(path), 1, "a bone map is UTF-8 text") from None
        except (json.JSONDecodeError, RecursionError) as e:
            line = getattr(e, "lineno", 1)
            raise ParseError(str(path), line, f"not a bone map (JSON): {getattr(e, 'msg', e)}") from None
        if not isinstance(data, dict) or not isinstance(data.get("map"), dict):
            raise ParseError(str(path), 1, 'a bone map is {"map": {"<source bone>": "<target bone>", ...}}')
        entries = data["map"]
        for s, t in entries.items():
            if not isinstance(t, str) or not s or not t:
                raise ParseError(str(path), 1, f"map entry {s!r}: the target must be a bone name, got {t!r}")
        return cls.of(entries)

    def resolve(self, source: Skeleton, target: Skeleton) -> list[tuple[int, int]]:
        """``(source bone, target bone)`` indices, the pelvis pair first (the source's pelvis onto the
        target's unless the map names a source bone for the target's pelvis).

        Raises:
            BoneNameError: A name that is not a bone of its skeleton (the first few and the count), or a
                target bone mapped twice.
        """
        unknown = [f"source {s!r}" for s, _ in self.pairs if _real(source, s) is None]
        unknown += [f"target {t!r}" for _, t in self.pairs if _real(target, t) is None]
        if unknown:
            raise BoneNameError(
                f"the bone map names {len(unknown)} bones that do not exist: {_first(unknown, 5)}; "
                f"source bones: {_first(_names(source), 40)}; target bones: {_first(_names(target), 40)}"
            )
        named = {_real(target, t) for _, t in self.pairs}
        pelvis_t = find_humanoid(target).pelvis
        out = [] if pelvis_t in named else [(find_humanoid(source).pelvis, pelvis_t)]
        seen = {t: "the pelvis" for _, t in out}
        for s, t in self.pairs:
            si, ti = _real(source, s), _real(target, t)
            assert si is not None and ti is not None
            if ti in seen and (si, ti) not in out:
                raise BoneNameError(f"target bone {t!r} is mapped twice (from {seen[ti]} and {s!r})")
            if (si, ti) not in out:
                out.append((si, ti))
                seen[ti] = repr(s)
        return out


def _real(skel: Skeleton, name: str) -> int | None:
    """A bone of the file (never a BVH reader's helper bone) by name, case-insensitively."""
    i = skel.find(name)
    return i if i is not None and not skel.bones[i].helper else None


def _first(names: list[str], k: int) -> str:
    """The first ``k`` of ``names``, and how many in all when there are more (one short error line)."""
    return ", ".join(names[:k]) + (f", ... ({len(names)} in all)" if len(names) > k else "")


def _names(skel: Skeleton) -> list[str]:
    return [b.name for b in skel.bones if not b.helper]


def auto_map(source: Skeleton, target: Skeleton) -> BoneMap:
    """The map of two humanoids by :func:`~ik_viewer.model.humanoid.find_humanoid` (CMU,
    MotionBuilder, Mixamo, Bandai, DAZ and Biovision names, checked against the chains): the pelvis
    to the pelvis, each limb segment to its namesake, the neck and the head; the spines bone for bone
    when they have as many, else their two ends (the target's spine bones in between follow a bend
    spread over them); a ground root to a ground root when both have one; then any other bone to the
    source bone of the same name (prefix and case aside) under the same mapped bone (fingers, CMU's
    hip joints), so that a rig onto itself is mapped whole. No target bone is mapped twice."""
    hs, ht = find_humanoid(source), find_humanoid(target)
    pairs: list[tuple[int, int]] = [(hs.pelvis, ht.pelvis)]
    if hs.ground is not None and ht.ground is not None:
        pairs.append((hs.ground, ht.ground))
    roles = [f"{side}_{part}" for side in SIDES for part in SIDE_PARTS] + ["neck", "head"]
    for role in roles:
        s, t = hs.roles.get(role), ht.roles.get(role)
        if s is not None and t is not None and _has_direction(source, s):
            pairs.append((s, t))
    if hs.spine and ht.spine:
        if len(hs.spine) == len(ht.spine):
            pairs.extend(zip(hs.spine, ht.spine))
        else:
            pairs.append((hs.spine[-1], ht.spine[-1]))
            if len(hs.spine) > 1 and len(ht.spine) > 1:
                pairs.append((hs.spine[0], ht.spine[0]))
    pairs = _by_name(source, target, _once(pairs))
    return BoneMap(tuple((source.bones[s].name, target.bones[t].name) for s, t in pairs))


def _has_direction(skel: Skeleton, bone: int) -> bool:
    """Whether a bone's segment points somewhere: a length, or a child to take it from (Bandai's toes end
    where they start, so their turn says nothing; a target's toes then keep their rest under the foot)."""
    return skel.bones[bone].length > 1e-12 or bool(skel.children(bone))


def _once(pairs: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """The pairs with each target bone once (its first pair)."""
    out: dict[int, int] = {}
    for s, t in pairs:
        out.setdefault(t, s)
    return [(s, t) for t, s in out.items()]


def _by_name(source: Skeleton, target: Skeleton, pairs: list[tuple[int, int]]) -> list[tuple[int, int]]:
    """``pairs`` and, parents first, each other target bone whose name (``prefix:`` and case aside) is a
    source bone's not yet mapped, when the two hang from bones mapped onto each other."""
    onto = {t: s for s, t in pairs}
    used = {s for s, _ in pairs}
    names: dict[str, int] = {}
    for b in source.bones:
        if not b.helper:
            names.setdefault(b.name.rsplit(":", 1)[-1].lower(), b.index)
    out = list(pairs)
    for i in target.fk_order:
        b = target.bones[i]
        if b.helper or i in onto:
            continue
        s = names.get(b.name.rsplit(":", 1)[-1].lower())
        if s is None or s in used:
            continue
        if _mapped_above(target, i, onto) == _mapped_above_source(source, s, used):
            onto[i] = s
            used.add(s)
            out.append((s, i))
    return out


def _mapped_above(skel: Skeleton, i: int, onto: dict[int, int]) -> int | None:
    """The source bone of the nearest mapped target bone above ``i``."""
    p = skel.bones[i].parent
    while p >= 0 and p not in onto:
        p = skel.bones[p].parent
    return onto[p] if p >= 0 else None


def _mapped_above_source(skel: Skeleton, i: int, used: set[int]) -> int | None:
    """The nearest mapped source bone above source bone ``i``."""
    p = skel.bones[i].parent
    while p >= 0 and p not in used:
        p = skel.bones[p].parent
    return p if p >= 0 else None


def check_humanoids(source: Skeleton, target: Skeleton) -> None:
    """Both skeletons must be humanoids: two legs (a thigh and a shin each) and two arms (an upper arm and a
    forearm each).

    Raises:
        IKViewerError: One message naming, for each file that is not, the limbs found and those not found.
    """
    needed = ("left leg", "right leg", "left arm", "right arm")
    parts, bad = [], False
    for which, skel in (("source", source), ("target", target)):
        limbs = find_humanoid(skel).limbs()
        found = ", ".join(k for k, v in limbs.items() if v) or "nothing"
        missing = ", ".join(k for k, v in limbs.items() if not v) or "nothing"
        name = skel.path or skel.name or "skeleton"
        if all(limbs[k] for k in needed):
            parts.append(f"the {which} {name} is one (found: {found})")
            continue
        bad = True
        what = "has no legs" if not (limbs["left leg"] or limbs["right leg"]) else "is not a humanoid"
        parts.append(f"the {which} {name} {what} (found: {found}; not found: {missing})")
    if bad:
        raise IKViewerError(
            "retargeting needs two humanoids (two legs and two arms each, by name or shape): " + "; ".join(parts)
        )


def check_needed(source: Skeleton, target: Skeleton, pairs: list[tuple[int, int]]) -> None:
    """The target must have legs, and each of its :data:`NEEDED_PARTS` must be mapped.

    Raises:
        IKViewerError: A target with no legs, or the unmapped bones with the map lines to add.
    """
    ht = find_humanoid(target)
    if not any(len(ht.leg(side)) >= 2 for side in SIDES):  # a thigh and a shin
        raise IKViewerError(
            f"the target {target.path or target.name or 'skeleton'} has no legs (no thigh and shin found by name "
            "or shape); retargeting needs them"
        )
    mapped = {t for _, t in pairs}
    hs = find_humanoid(source)
    missing = []
    for side in SIDES:
        for part in NEEDED_PARTS:
            t = ht.roles.get(f"{side}_{part}")
            if t is not None and t not in mapped:
                s = hs.roles.get(f"{side}_{part}")
                guess = source.bones[s].name if s is not None else "<source bone>"
                missing.append((target.bones[t].name, guess))
    if missing:
        lines = ", ".join(f'"{s}": "{t}"' for t, s in missing)
        raise IKViewerError(
            f'target bones not mapped: {", ".join(t for t, _ in missing)}; add to the map: {{"map": {{{lines}}}}}'
        )
