"""Which source segment each target segment follows: :class:`BoneMap`, its JSON file, :func:`auto_map`.

A bone map file is ``{"map": {"<source bone or joint>": "<target joint or bone>", ...}}``, names as
written in each file. An entry means that the target's segment follows the source's: an ASF
bone's segment runs from its start to its end, a BVH joint's from the joint to its next joint.
The root always maps to the root.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass

from ik_viewer.errors import BoneNameError, IKViewerError, ParseError
from ik_viewer.formats._text import PathLike, open_text_source, write_text_atomic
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
        """``(source bone, target bone)`` indices, the roots first.

        Raises:
            BoneNameError: A name that is not a bone of its skeleton (listing them all), or a
                target bone mapped twice.
        """
        unknown = [f"source {s!r}" for s, _ in self.pairs if _real(source, s) is None]
        unknown += [f"target {t!r}" for _, t in self.pairs if _real(target, t) is None]
        if unknown:
            raise BoneNameError(
                f"the bone map names bones that do not exist: {', '.join(unknown)}; "
                f"source bones: {', '.join(_names(source))}; target bones: {', '.join(_names(target))}"
            )
        out = [(0, 0)]
        seen = {0: "the root"}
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


def _names(skel: Skeleton) -> list[str]:
    return [b.name for b in skel.bones if not b.helper]


def auto_map(source: Skeleton, target: Skeleton) -> BoneMap:
    """The map of two humanoids by :func:`~ik_viewer.model.humanoid.find_humanoid` (CMU,
    MotionBuilder, Mixamo and Biovision names, checked against the chains): each limb segment to
    its namesake, the neck and the head, and the two spines' ends (the target's spine bones in
    between follow a bend spread over them)."""
    hs, ht = find_humanoid(source), find_humanoid(target)
    pairs: list[tuple[str, str]] = [(source.bones[0].name, target.bones[0].name)]
    roles = [f"{side}_{part}" for side in SIDES for part in SIDE_PARTS] + ["neck", "head"]
    for role in roles:
        s, t = hs.roles.get(role), ht.roles.get(role)
        if s is not None and t is not None:
            pairs.append((source.bones[s].name, target.bones[t].name))
    if hs.spine and ht.spine:
        pairs.append((source.bones[hs.spine[-1]].name, target.bones[ht.spine[-1]].name))
        if len(hs.spine) > 1 and len(ht.spine) > 1:
            pairs.append((source.bones[hs.spine[0]].name, target.bones[ht.spine[0]].name))
    return BoneMap(tuple(dict.fromkeys(pairs)))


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
