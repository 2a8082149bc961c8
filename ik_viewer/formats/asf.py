"""Reader for Acclaim skeleton (ASF) files, as real files write them.

See "ASF/AMC" in ``docs/formats.md`` for the quirks handled: any case, tabs, CRLF,
comments, parentheses and commas as white space, optional ``id``/``dof``/
``limits``, limits split over continuation lines, ``inf`` limits, non-unit
directions, hierarchy lines in any order and several per parent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import ParseError
from ik_viewer.files import PathLike, open_text_source
from ik_viewer.model.rotations import AXIS_INDEX, euler_matrix
from ik_viewer.model.skeleton import DOF_TOKENS, MAX_MAGNITUDE, ROTATION_DOFS, Bone, Skeleton, beyond_magnitude

from ._text import MAX_PREAMBLE_LINES, iter_lines, parse_float, split_tokens

SECTIONS = (
    ":version",
    ":name",
    ":units",
    ":documentation",
    ":root",
    ":bonedata",
    ":hierarchy",
    ":skin",
)
ROOT_ORDER_TOKENS = ("tx", "ty", "tz", "rx", "ry", "rz")
_SEPARATORS = str.maketrans({"(": " ", ")": " ", ",": " "})


def _tokens(text: str) -> list[str]:
    return split_tokens(text.split("#", 1)[0].translate(_SEPARATORS))


def _axis_order(token: str, path: str, line: int) -> str:
    order = token.lower()
    if sorted(order) != ["x", "y", "z"]:
        raise ParseError(path, line, f"expected an axis order such as XYZ, got {token!r}")
    return order


def _axis_frame(order: str, angles_xyz: tuple[float, ...], scale: float) -> NDArray[np.float64]:
    """The frame of an ``axis ax ay az ORDER`` line (or the root's ``orientation``).

    The three values are always the angles about x, y and z; ``order`` only says
    which is applied first, so ``axis 10 20 30 ZYX`` is ``Rx(10)·Ry(20)·Rz(30)``.
    """
    return euler_matrix(order, np.array([angles_xyz[AXIS_INDEX[a]] for a in order]) * scale)


@dataclass
class _BoneDraft:
    line: int
    name: str | None = None
    name_line: int = 0
    direction: tuple[float, float, float] | None = None
    direction_line: int = 0
    length: float | None = None
    axis: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis_order: str = "xyz"
    dofs: tuple[str, ...] = ()
    dof_line: int = 0
    limits: list[float] = field(default_factory=list)
    limits_line: int = 0


@dataclass
class _Reader:
    path: str
    angle_scale: float = math.pi / 180.0
    angle_unit: str = "deg"
    length_unit: float | None = None
    name: str = ""
    root_order: tuple[str, ...] = ROOT_ORDER_TOKENS
    root_axis_order: str = "xyz"
    root_position: tuple[float, ...] = (0.0, 0.0, 0.0)
    root_orientation: tuple[float, ...] = (0.0, 0.0, 0.0)
    drafts: list[_BoneDraft] = field(default_factory=list)
    names_lower: set[str] = field(default_factory=lambda: {"root"})
    current: _BoneDraft | None = None
    in_limits: bool = False
    edges: list[tuple[int, str, str]] = field(default_factory=list)
    hierarchy_state: str = ""  # "", "open" (after begin), "closed" (after end)
    hierarchy_line: int = 0
    section: str = ""

    # --- per-section line handlers -------------------------------------
    def floats(
        self, toks: list[str], n: int, line: int, what: str, allow_inf: bool = False, bounded: bool = True
    ) -> tuple[float, ...]:
        if len(toks) < n:
            raise ParseError(self.path, line, f"expected {n} numbers for {what}, got {len(toks)}")
        values = tuple(parse_float(t, self.path, line, what, allow_inf) for t in toks[:n])
        for v, t in zip(values, toks):
            if bounded and MAX_MAGNITUDE < abs(v) < math.inf:  # (joint limits may be infinite: they only compare)
                raise ParseError(self.path, line, beyond_magnitude(what, t))
        return values

    def units(self, toks: list[str], line: int) -> None:
        key = toks[0].lower()
        if len(toks) < 2:
            return
        if key == "angle":
            unit = toks[1].lower()
            if unit.startswith("deg"):
                self.angle_unit, self.angle_scale = "deg", math.pi / 180.0
            elif unit.startswith("rad"):
                self.angle_unit, self.angle_scale = "rad", 1.0
            else:
                raise ParseError(self.path, line, f"expected 'angle deg' or 'angle rad', got {toks[1]!r}")
        elif key == "length":
            # 'length m' (no number): kept raw, the scale guessed by the viewer
            self.length_unit = parse_float(toks[1], self.path, line, "length unit") if _is_number(toks[1]) else None

    def root(self, toks: list[str], line: int) -> None:
        key, rest = toks[0].lower(), toks[1:]
        if key == "order":
            order = tuple(t.lower() for t in rest)
            bad = [t for t in rest if t.lower() not in ROOT_ORDER_TOKENS]
            if bad or len(set(order)) != len(order):
                raise ParseError(
                    self.path, line, f"expected root order tokens from TX TY TZ RX RY RZ, got {' '.join(rest)!r}"
                )
            self.root_order = order
        elif key == "axis":
            if not rest:
                raise ParseError(self.path, line, "expected an axis order such as XYZ after 'axis'")
            self.root_axis_order = _axis_order(rest[0], self.path, line)
        elif key == "position":
            self.root_position = self.floats(rest, 3, line, "root position")
        elif key == "orientation":
            self.root_orientation = self.floats(rest, 3, line, "root orientation")
        else:
            raise ParseError(
                self.path, line, f"expected order, axis, position or orientation in :root, got {toks[0]!r}"
            )

    def bonedata(self, toks: list[str], line: int) -> None:
        key, rest = toks[0].lower(), toks[1:]
        bone = self.current
        if bone is None:
            if key != "begin":
                raise ParseError(self.path, line, f"expected 'begin' of a bone block, got {toks[0]!r}")
            self.current = _BoneDraft(line=line)
            return
        if key == "begin":
            raise ParseError(
                self.path, line, f"'begin' inside the bone block opened at line {bone.line}; expected 'end'"
            )
        if self.in_limits and _is_number(toks[0]):
            bone.limits.extend(self.floats(toks, len(toks), line, "limits", allow_inf=True))
            return
        self.in_limits = False
        if key == "end":
            self.finish_bone(bone, line)
            self.current = None
        elif key == "name":
            if not rest:
                raise ParseError(self.path, line, "expected a bone name after 'name'")
            bone.name, bone.name_line = rest[0], line
        elif key == "direction":
            bone.direction = self.floats(rest, 3, line, "direction", bounded=False)  # type: ignore[assignment]
            bone.direction_line = line
        elif key == "length":
            bone.length = self.floats(rest, 1, line, "length")[0]
            if bone.length < 0:
                raise ParseError(self.path, line, f"expected a length >= 0, got {bone.length}")
        elif key == "axis":
            bone.axis = self.floats(rest, 3, line, "axis")  # type: ignore[assignment]
            if len(rest) > 3:
                bone.axis_order = _axis_order(rest[3], self.path, line)
        elif key == "dof":
            dofs = tuple(t.lower() for t in rest)
            for t in rest:
                if t.lower() not in DOF_TOKENS:
                    raise ParseError(self.path, line, f"unknown dof {t!r}; expected some of {' '.join(DOF_TOKENS)}")
            if len(set(dofs)) != len(dofs):
                raise ParseError(self.path, line, f"repeated dof token in {' '.join(rest)!r}")
            bone.dofs, bone.dof_line = dofs, line
        elif key == "limits":
            bone.limits = list(self.floats(rest, len(rest), line, "limits", allow_inf=True))
            bone.limits_line, self.in_limits = line, True
        # id, bodymass, cofmass and vendor extras are ignored.

    def finish_bone(self, bone: _BoneDraft, line: int) -> None:
        where = f"the bone block opened at line {bone.line}"
        if bone.name is None:
            raise ParseError(self.path, line, f"{where} has no 'name'")
        if bone.name.lower() in self.names_lower:
            raise ParseError(self.path, bone.name_line, f"duplicate bone name {bone.name!r}")
        if bone.direction is None:
            raise ParseError(self.path, line, f"{where} ({bone.name}) has no 'direction'")
        if bone.length is None:
            raise ParseError(self.path, line, f"{where} ({bone.name}) has no 'length'")
        if not any(bone.direction):
            raise ParseError(
                self.path, bone.direction_line, f"bone {bone.name!r} has a zero direction; expected a non-zero vector"
            )
        if bone.limits_line and len(bone.limits) != 2 * len(bone.dofs):
            raise ParseError(
                self.path,
                bone.limits_line,
                f"bone {bone.name!r} has {len(bone.dofs)} dofs but {len(bone.limits)} limit values; "
                f"expected {len(bone.dofs)} (low high) pairs",
            )
        for lo, hi in zip(bone.limits[::2], bone.limits[1::2]):
            if lo > hi:
                raise ParseError(
                    self.path, bone.limits_line, f"bone {bone.name!r} has a limit ({lo} {hi}) with low > high"
                )
        self.drafts.append(bone)
        self.names_lower.add(bone.name.lower())

    def hierarchy(self, toks: list[str], line: int) -> None:
        key = toks[0].lower()
        if self.hierarchy_state == "":
            if key != "begin":
                raise ParseError(self.path, line, f"expected 'begin' after :hierarchy, got {toks[0]!r}")
            self.hierarchy_state = "open"
        elif self.hierarchy_state == "open":
            if key == "end" and len(toks) == 1:
                self.hierarchy_state = "closed"
            elif len(toks) < 2:
                raise ParseError(self.path, line, f"expected 'parent child ...' in :hierarchy, got {toks[0]!r}")
            else:
                self.edges.extend((line, toks[0], child) for child in toks[1:])
        else:
            raise ParseError(
                self.path, line, f"expected a section keyword after the hierarchy's 'end', got {toks[0]!r}"
            )

    # --- whole file ----------------------------------------------------
    def build(self, last_line: int) -> Skeleton:
        if self.current is not None:
            raise ParseError(
                self.path,
                last_line,
                f"the bone block opened at line {self.current.line} has no 'end' (file truncated?)",
            )
        if self.hierarchy_state == "":
            raise ParseError(self.path, last_line, "missing :hierarchy section (expected ':hierarchy' then 'begin')")
        if self.hierarchy_state == "open":
            raise ParseError(self.path, last_line, f"the :hierarchy opened at line {self.hierarchy_line} has no 'end'")
        if not self.drafts:
            raise ParseError(self.path, last_line, "no bones: expected :bonedata with 'begin' ... 'end' blocks")
        names = ["root"] + [d.name for d in self.drafts if d.name]
        index = {n.lower(): i for i, n in enumerate(names)}
        parent = [-1] * len(names)
        parent_line = [0] * len(names)
        for line, p, c in self.edges:
            for n in (p, c):
                if n.lower() not in index:
                    raise ParseError(self.path, line, f"unknown bone {n!r} in :hierarchy; it is not in :bonedata")
            pi, ci = index[p.lower()], index[c.lower()]
            if ci == 0:
                raise ParseError(self.path, line, "the root cannot be a child in :hierarchy")
            if parent[ci] >= 0 and parent[ci] != pi:
                raise ParseError(
                    self.path,
                    line,
                    f"bone {c!r} already has parent {names[parent[ci]]!r} (line {parent_line[ci]})",
                )
            parent[ci], parent_line[ci] = pi, line
        reaches_root = [True] + [False] * (len(names) - 1)
        for i in range(1, len(names)):
            walk: dict[int, int] = {}  # bones from i upwards not yet known to hang from root -> step
            j = i
            while not reaches_root[j]:
                if j in walk:
                    loop = " -> ".join(names[q] for q in list(walk)[walk[j] :] + [j])
                    raise ParseError(self.path, parent_line[j], f"cycle in :hierarchy: {loop}")
                if parent[j] < 0:
                    raise ParseError(
                        self.path,
                        self.drafts[j - 1].line,
                        f"bone {names[j]!r} has no parent in :hierarchy; expected it to hang from root",
                    )
                walk[j] = len(walk)
                j = parent[j]
            for q in walk:
                reaches_root[q] = True
        return self.skeleton(names, parent)

    def skeleton(self, names: list[str], parent: list[int]) -> Skeleton:
        s = self.angle_scale
        inf = np.full((len(self.root_order), 2), [-np.inf, np.inf])
        bones = [
            Bone(
                name="root",
                index=0,
                parent=-1,
                direction_world=np.zeros(3),
                length=0.0,
                C_world_axis=_axis_frame(self.root_axis_order, self.root_orientation, s),
                dofs=self.root_order,
                limits=inf,
                dof_start=0,
            )
        ]
        start = len(self.root_order)
        for i, d in enumerate(self.drafts, start=1):
            assert d.direction is not None and d.length is not None and d.name is not None
            direction = np.array(d.direction)
            limits = np.array(d.limits, dtype=np.float64).reshape(-1, 2)
            if not d.limits_line:
                limits = np.full((len(d.dofs), 2), [-np.inf, np.inf])
            for k, tok in enumerate(d.dofs):
                if tok in ROTATION_DOFS:
                    limits[k] *= s
            bones.append(
                Bone(
                    name=d.name,
                    index=i,
                    parent=parent[i],
                    direction_world=_unit(direction),
                    length=float(d.length),
                    C_world_axis=_axis_frame(d.axis_order, d.axis, s),
                    dofs=d.dofs,
                    limits=limits,
                    dof_start=start,
                    line=d.line,
                )
            )
            start += len(d.dofs)
        for b in bones:
            for arr in (b.direction_world, b.C_world_axis, b.limits):
                arr.flags.writeable = False
        return Skeleton(
            bones=tuple(bones),
            root_position=np.array(self.root_position),
            name=self.name,
            path=self.path,
            length_unit=self.length_unit,
            angle_unit=self.angle_unit,
        )


def _unit(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """``v / |v|`` without under- or overflow for tiny or huge components."""
    scaled = v / np.abs(v).max()
    return scaled / np.linalg.norm(scaled)


def _is_number(token: str) -> bool:
    """Whether ``float`` reads ``token`` (meant as a number: :func:`parse_float` then checks it)."""
    try:
        float(token)
    except ValueError:
        return False
    return True


def load_asf(path: PathLike) -> Skeleton:
    """Read an ASF skeleton.

    Args:
        path: The ``.asf`` file.

    Returns:
        A frozen :class:`Skeleton` whose ``bone_names`` are ``"root"`` then the
        bones in file order.

    Raises:
        ParseError: On any malformed input, naming the file and the line.
    """
    p = str(path)
    r = _Reader(p)
    last = 0
    with open_text_source(path) as f:
        for line, text in iter_lines(f, p):
            last = line
            toks = _tokens(text)
            if not toks:
                if r.section == "" and line > MAX_PREAMBLE_LINES:
                    raise ParseError(p, line, f"no section keyword in the first {MAX_PREAMBLE_LINES} lines; not an ASF")
                continue
            head = toks[0].lower()
            if head.startswith(":") and (r.section != ":documentation" or head in SECTIONS):
                if r.section == ":bonedata" and r.current is not None:
                    raise ParseError(
                        p, line, f"{toks[0]} inside the bone block opened at line {r.current.line}; expected 'end'"
                    )
                r.section, r.in_limits = head, False
                if head == ":name" and len(toks) > 1:
                    r.name = " ".join(toks[1:])
                elif head == ":hierarchy":
                    r.hierarchy_line = line
                continue
            if r.section == "":
                raise ParseError(
                    p, line, f"expected an ASF section keyword such as ':version' or ':root', got {toks[0][:40]!r}"
                )
            if r.section == ":units":
                r.units(toks, line)
            elif r.section == ":root":
                r.root(toks, line)
            elif r.section == ":bonedata":
                r.bonedata(toks, line)
            elif r.section == ":hierarchy":
                r.hierarchy(toks, line)
            # :version, :name, :documentation, :skin and unknown sections carry no model data.
    if last == 0:
        raise ParseError(p, 1, "empty file; expected an ASF skeleton")
    return r.build(last)
