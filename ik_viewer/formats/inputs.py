"""What the command line and the viewer start from: the files, the start pose and the DOF locks.

Core (numpy and the standard library only). Each rule is written here once and
used by ``fk``, ``solve``, ``view`` and ``render`` alike:

* :func:`load_inputs`: the given ASF (and AMC) or BVH file, or the bundled
  humanoid; :func:`write_motion`: a pose or a motion as AMC, BVH or glTF
  (``.glb``, ``.gltf``), chosen by the extension; :func:`write_acclaim`: an ASF and its AMC, both or neither;
  :func:`check_outputs`: no output overwrites an input or another output.
* :func:`start_pose`: a frame numbered as written in the AMC, its first frame,
  or the rest pose.
* :func:`parse_lock` and :func:`resolve_locks`: ``BONE:rx,ry`` text to a
  checked ``{bone: frozenset(dofs)}`` that :func:`~ik_viewer.solve_ik` takes as
  it is.

Lock conventions: a :data:`LockSpec` is what a user writes, ``(bone, dofs)``
with an empty ``dofs`` meaning every DOF of the bone (``solve_ik``'s own
convention for ``locked``). :func:`resolve_locks` turns specs into
:data:`Locks`: canonical bone names, every locked DOF listed explicitly, no
empty sets, so one DOF of a whole-locked bone can be freed again.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

from ik_viewer.errors import ChainError, IKViewerError
from ik_viewer.model.skeleton import Motion, Pose, Skeleton
from ik_viewer.resources import default_motion_path, default_skeleton_path

from ._files import atomic_files, same_file
from ._text import PathLike
from .amc import iter_amc, load_amc, write_amc
from .asf import load_asf
from .bvh import format_asf, load_bvh, write_bvh
from .gltf import GLTF_SUFFIXES, output_paths, write_gltf

LockSpec = tuple[str, tuple[str, ...]]
"""One lock as a user gives it: ``(bone, (dof, ...))``; no DOFs locks every DOF of the bone."""

Locks = dict[str, frozenset[str]]
"""Resolved locks: ``{bone name as written: locked DOF tokens}``, never an empty set."""


@dataclass(frozen=True)
class Inputs:
    """The loaded files.

    Attributes:
        skeleton: The skeleton.
        motion: The motion, or ``None`` without an AMC.
        skeleton_path: The ASF's or BVH file's path (the bundled ASF when none was given).
        motion_path: The AMC's path, the BVH file's (it holds the motion too), or ``None``.
        warning: What the user is told when the files load but not as given, else ``None``:
            a BVH file with ``Frames: 0`` is its skeleton alone (``motion`` is ``None``, the
            rest pose is shown); ``fk``, ``solve``, ``render`` and the viewer say so, and the
            edit commands refuse it (:meth:`require_motion`).
        frame_time: Such a file's ``Frame Time`` (seconds, as written), kept for a re-write;
            else ``None`` (a motion has its own).
    """

    skeleton: Skeleton
    motion: Motion | None
    skeleton_path: str
    motion_path: str | None
    warning: str | None = None
    frame_time: float | None = None

    def require_motion(self) -> Motion:
        """The motion, for the commands that edit one.

        Raises:
            IKViewerError: No motion file was given, or the BVH file has no frames.
        """
        if self.motion is not None:
            return self.motion
        if self.motion_path is not None:
            raise IKViewerError(f"{self.motion_path}: the motion has no frames (Frames: 0)")
        raise IKViewerError("a motion (AMC) file is needed")

    @property
    def is_bvh(self) -> bool:
        """True when the skeleton and motion came from one BVH file."""
        return is_bvh_path(self.skeleton_path)


def is_bvh_path(path: PathLike) -> bool:
    """True for a ``.bvh`` file name (any case): skeleton and motion in one file."""
    return Path(path).suffix.lower() == ".bvh"


@dataclass(frozen=True)
class StartPose:
    """The pose to start from.

    Attributes:
        pose: The pose.
        index: Its 0-based index in the motion, or ``None`` for the rest pose.
        frame: Its frame number as written in the AMC, or ``None`` for the rest pose.
    """

    pose: Pose
    index: int | None
    frame: int | None


def load_inputs(skeleton_path: str | None, motion_path: str | None, *, default_motion: bool = False) -> Inputs:
    """Load the given files, or the bundled skeleton when no skeleton is given.

    Args:
        skeleton_path: An ASF file, a BVH file (``.bvh`` in any case: skeleton
            and motion, frames numbered 1 to N), or ``None`` for the bundled humanoid.
        motion_path: An AMC file for that ASF skeleton, or ``None``.
        default_motion: With no skeleton and no motion given, also load the
            bundled walk (what the viewer opens on).

    Returns:
        The :class:`Inputs`. A BVH file with ``Frames: 0`` gives ``motion=None``,
        ``motion_path`` the BVH file's and a :attr:`~Inputs.warning`.

    Raises:
        ParseError: A malformed file (``FILE:LINE: message``).
        IKViewerError: A file that cannot be read, or a motion file beside a BVH file.
    """
    if skeleton_path is not None and is_bvh_path(skeleton_path):
        if motion_path is not None:
            raise IKViewerError(f"{motion_path}: a BVH file holds its own motion; give {skeleton_path} alone")
        bvh_skel, bvh_motion = load_bvh(skeleton_path)
        if len(bvh_motion) == 0:  # a skeleton without motion: FK and IK start from the rest pose
            warning = f"{skeleton_path}: the motion has no frames (Frames: 0); using the rest pose"
            return Inputs(bvh_skel, None, skeleton_path, skeleton_path, warning, bvh_motion.frame_time)
        return Inputs(bvh_skel, bvh_motion, skeleton_path, skeleton_path)
    if motion_path is not None and is_bvh_path(motion_path):
        raise IKViewerError(f"{motion_path}: a BVH file holds its own skeleton; give it alone, without an ASF")
    if skeleton_path is None:
        skeleton_path = str(default_skeleton_path())
        if default_motion and motion_path is None:
            motion_path = str(default_motion_path())
    skel = load_asf(skeleton_path)
    motion = load_amc(motion_path, skel) if motion_path else None
    return Inputs(skel, motion, skeleton_path, motion_path)


def write_motion(
    path: PathLike,
    skel: Skeleton,
    motion: Motion | Pose,
    *,
    order: str | None = None,
    fps: float | None = None,
    names: str | None = None,
    mesh: bool = True,
) -> None:
    """Write a pose or a motion as AMC, BVH or glTF, chosen by ``path``'s extension (any case).

    Args:
        path: ``*.amc``, ``*.bvh``, ``*.glb`` or ``*.gltf`` (with ``*.bin`` beside it;
            see :func:`~ik_viewer.formats.gltf.write_gltf`).
        skel: The skeleton the values belong to.
        motion: A motion (its frame numbers are kept in an AMC) or one pose.
        order: BVH rotation order (``"ZYX"``...); None: a BVH skeleton keeps its
            own channels, an ASF skeleton gets ZYX (see :func:`~ik_viewer.formats.bvh.write_bvh`).
        fps: BVH or glTF frame rate; None: the motion's own ``Frame Time``, else 120.
        names: BVH joint names, None (as written) or ``"motionbuilder"``.
        mesh: glTF only: add the simple skinned body.

    Raises:
        IKViewerError: Another extension, an AMC for a BVH skeleton (its names
            are BVH's; ``ik-viewer convert`` writes the ASF/AMC pair), ``order``
            or ``names`` for glTF, a glTF motion without frames, or a file that
            cannot be written.
        SettingsError: A bad ``order`` or ``fps``.
    """
    kind = motion_format(path, skel)
    if kind in ("glb", "gltf"):
        if order is not None or names is not None:
            raise IKViewerError(f"{path}: a rotation order and joint names apply to BVH output only")
        write_gltf(path, skel, motion, mesh=mesh, fps=fps)
    elif kind == "bvh":
        if order is None and not is_bvh_path(skel.path):
            order = "ZYX"
        write_bvh(path, skel, motion, fps=fps, order=order, names=names)
    else:
        write_amc(path, skel, motion)


def write_acclaim(asf_path: PathLike, amc_path: PathLike, skel: Skeleton, motion: Motion | Pose) -> None:
    """Write an ASF skeleton and its AMC motion together: both files or neither.

    Args:
        asf_path: The ``.asf`` file.
        amc_path: The ``.amc`` file.
        skel: An ASF skeleton (:func:`~ik_viewer.formats.bvh.to_acclaim` of a BVH one).
        motion: Its motion (at least one frame: an AMC without frames is not read back) or one pose.

    Raises:
        IKViewerError: A motion without frames, names an ASF cannot hold, or a
            file that cannot be written (then neither file is changed).
    """
    if isinstance(motion, Motion) and len(motion) == 0:
        raise IKViewerError(f"{amc_path}: the motion has no frames, and an AMC file needs at least one")
    asf_text = format_asf(skel).encode("utf-8")
    with atomic_files(asf_path, amc_path) as (asf, amc):
        asf.write(asf_text)
        for chunk in iter_amc(skel, motion):
            amc.write(chunk.encode("utf-8"))


def check_outputs(outputs: Iterable[PathLike | None], inputs: Iterable[PathLike | None]) -> None:
    """Refuse, before anything is written, an output that is one of the inputs, or two outputs that are one file.

    A ``.gltf`` output counts with the ``.bin`` written beside it. Files are compared
    with :func:`os.path.samefile` (hard links and symbolic links too), and by their
    resolved paths when the output does not exist yet.
    ``None`` entries (an option not given) are left out.

    Raises:
        IKViewerError: Naming both paths.
    """
    ins = [i for i in inputs if i is not None]
    outs = [p for o in outputs if o is not None for p in output_paths(o)]  # a .gltf's .bin too
    for k, out in enumerate(outs):
        for i in ins:
            if same_file(out, i):
                raise IKViewerError(f"{out}: is the input {i}; refusing to overwrite an input (choose another name)")
        for other in outs[:k]:
            if same_file(out, other):
                raise IKViewerError(f"{out}: would be written twice (also as {other}); refusing to lose one of them")


def motion_format(path: PathLike, skel: Skeleton) -> str:
    """``"amc"``, ``"bvh"``, ``"glb"`` or ``"gltf"``: how :func:`write_motion` writes ``skel``'s motion to ``path``.

    Raises:
        IKViewerError: Another extension, or an AMC for a BVH skeleton.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".amc" and is_bvh_path(skel.path):
        raise IKViewerError(f"{path}: a BVH skeleton is saved as .bvh (`ik-viewer convert` writes ASF/AMC)")
    if suffix not in (".amc", ".bvh") + GLTF_SUFFIXES:
        raise IKViewerError(f"{path}: expected a .amc, .bvh, .glb or .gltf file name")
    return suffix[1:]


def start_pose(skel: Skeleton, motion: Motion | None, frame: int | None) -> StartPose:
    """The frame numbered ``frame`` (as written), else the motion's first frame, else the rest pose.

    Raises:
        IKViewerError: ``frame`` without a motion, or a frame number the motion does not have.
    """
    if motion is None:
        if frame is not None:
            raise IKViewerError("--frame needs a motion (AMC) file")
        return StartPose(skel.rest_pose(), None, None)
    index = 0 if frame is None else motion.index_of_frame(frame)
    return StartPose(motion[index], index, int(motion.frame_numbers[index]))


def parse_lock(text: str) -> LockSpec:
    """``"BONE:rx,ry"`` -> ``("BONE", ("rx", "ry"))``; ``"BONE"`` alone locks every DOF.

    Only the syntax: names are checked against a skeleton by :func:`resolve_locks`.

    Raises:
        IKViewerError: No bone name.
    """
    bone, _, dofs = text.partition(":")
    if not bone.strip():
        raise IKViewerError(f"expected BONE:rx,ry..., got {text!r}")
    return bone.strip(), tuple(d.strip().lower() for d in dofs.split(",") if d.strip())


def resolve_locks(skel: Skeleton, locks: Mapping[str, Iterable[str]] | Iterable[tuple[str, Iterable[str]]]) -> Locks:
    """Check lock requests against a skeleton and list every locked DOF.

    Args:
        skel: The skeleton.
        locks: ``{bone: dofs}`` or ``[(bone, dofs), ...]`` (a bone may repeat:
            its DOFs add up); empty ``dofs`` locks every DOF of the bone. Bone
            names and DOF tokens are case-insensitive.

    Returns:
        ``{bone name as written: frozenset of DOF tokens}``, bones in skeleton
        order; a valid ``locked`` argument of :func:`~ik_viewer.solve_ik`.

    Raises:
        BoneNameError: An unknown bone or DOF (the message lists the valid ones).
        ChainError: A whole bone locked that has no DOFs.
    """
    pairs = locks.items() if isinstance(locks, Mapping) else locks
    chosen: dict[int, set[str]] = {}
    for bone, dofs in pairs:
        b = skel.bone(bone)
        tokens = (dofs,) if isinstance(dofs, str) else tuple(dofs)
        if not tokens and not b.dofs:
            raise ChainError(f"cannot lock bone {b.name!r}: it has no DOFs")
        if tokens:  # as the bone writes them; dof_index raises with the valid tokens
            named = {b.dofs[skel.dof_index(b.name, t) - b.dof_start] for t in tokens}
        else:
            named = set(b.dofs)
        chosen.setdefault(b.index, set()).update(named)
    return {skel.bones[i].name: frozenset(d) for i, d in sorted(chosen.items())}
