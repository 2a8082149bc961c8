"""What the command line and the viewer read and write: the input files and the outputs.

Core (numpy and the standard library only). Each rule is written here once and
used by ``fk``, ``solve``, ``view`` and ``render`` alike (the start pose and the
DOF locks are :mod:`ik_viewer.formats.start`'s):

* :func:`load_inputs`: the given ASF (and AMC) or BVH file, or the bundled
  humanoid; :func:`write_motion`: a pose or a motion as AMC, BVH or glTF
  (``.glb``, ``.gltf``), chosen by the extension; :func:`write_acclaim`: an ASF and its AMC, both or neither;
  :func:`check_outputs`: no output overwrites an input or another output, nor a ``.bin``
  that is not the replaced ``.gltf``'s own (:func:`check_sidecars`).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote

from ik_viewer.errors import IKViewerError, shown_path
from ik_viewer.files import PathLike, atomic_files, not_regular, same_file
from ik_viewer.model.skeleton import Motion, Pose, Skeleton
from ik_viewer.resources import default_motion_path, default_skeleton_path

from .amc import iter_amc, load_amc, write_amc
from .asf import load_asf
from .asf_write import format_asf
from .bvh import load_bvh, write_bvh
from .gltf import GLTF_SUFFIXES, READ_SUFFIXES, GltfInfo, bin_path, load_gltf, output_paths, write_gltf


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
        gltf: For a glTF or VRM file, what :func:`~ik_viewer.formats.gltf.load_gltf` read
            besides (the animation used, its rate, the skins, a VRM humanoid map); else None.
    """

    skeleton: Skeleton
    motion: Motion | None
    skeleton_path: str
    motion_path: str | None
    warning: str | None = None
    frame_time: float | None = None
    gltf: GltfInfo | None = None

    def require_motion(self) -> Motion:
        """The motion, for the commands that edit one.

        Raises:
            IKViewerError: No motion file was given, or the BVH file has no frames.
        """
        if self.motion is not None:
            return self.motion
        if self.gltf is not None:
            raise IKViewerError(f"{self.skeleton_path}: has no animation, and a motion is needed")
        if self.motion_path is not None:
            raise IKViewerError(f"{shown_path(self.motion_path)}: the motion has no frames (Frames: 0)")
        raise IKViewerError("a motion (AMC) file is needed")

    @property
    def files(self) -> tuple[str, ...]:
        """Every file read: the skeleton's, the motion's, and the buffers and images a ``.gltf`` names."""
        named = [self.skeleton_path, self.motion_path, *(self.gltf.files if self.gltf is not None else ())]
        return tuple(dict.fromkeys(p for p in named if p is not None))

    @property
    def is_bvh(self) -> bool:
        """True when the skeleton and motion came from one BVH file."""
        return is_bvh_path(self.skeleton_path)


def is_bvh_path(path: PathLike) -> bool:
    """True for a ``.bvh`` file name (any case): skeleton and motion in one file."""
    return Path(path).suffix.lower() == ".bvh"


def is_gltf_path(path: PathLike) -> bool:
    """True for a ``.glb``, ``.gltf`` or ``.vrm`` file name (any case): a character, and its animations."""
    return Path(path).suffix.lower() in READ_SUFFIXES


def holds_skeleton(path: PathLike) -> bool:
    """True for a file that holds its skeleton and its motion together (BVH, glTF, VRM)."""
    return is_bvh_path(path) or is_gltf_path(path)


def load_inputs(
    skeleton_path: str | None,
    motion_path: str | None,
    *,
    default_motion: bool = False,
    animation: str | int | None = None,
    fps: float | None = None,
    meshes: bool = False,
) -> Inputs:
    """Load the given files, or the bundled skeleton when no skeleton is given.

    Args:
        skeleton_path: An ASF file, a BVH file (``.bvh`` in any case: skeleton
            and motion, frames numbered 1 to N), or ``None`` for the bundled humanoid.
        motion_path: An AMC file for that ASF skeleton, or ``None``.
        default_motion: With no skeleton and no motion given, also load the
            bundled walk (what the viewer opens on).
        animation: A glTF file's animation, by name or index (None: the first).
        fps: The rate a glTF animation is sampled at when its keys lie on no one grid.
        meshes: A glTF file's meshes, images and node tree too (``Inputs.gltf``; what the viewer draws).

    Returns:
        The :class:`Inputs`. A BVH file with ``Frames: 0`` gives ``motion=None``,
        ``motion_path`` the BVH file's and a :attr:`~Inputs.warning`.

    Raises:
        ParseError: A malformed file (``FILE:LINE: message``).
        IKViewerError: A file that cannot be read, or a motion file beside a BVH file.
    """
    if skeleton_path is not None and is_gltf_path(skeleton_path):
        if motion_path is not None:
            raise IKViewerError(f"{motion_path}: a glTF file holds its own animations; give {skeleton_path} alone")
        skel, motion, info = load_gltf(skeleton_path, animation, fps, meshes=meshes)
        warning = None if motion is not None else f"{skeleton_path}: has no animation; using the rest pose"
        return Inputs(skel, motion, skeleton_path, skeleton_path, warning, gltf=info)
    if animation is not None:
        raise IKViewerError("--animation applies to a glTF file (.glb, .gltf, .vrm)")
    if skeleton_path is not None and is_bvh_path(skeleton_path):
        if motion_path is not None:
            raise IKViewerError(
                f"{shown_path(motion_path)}: a BVH file holds its own motion; give {shown_path(skeleton_path)} alone"
            )
        bvh_skel, bvh_motion = load_bvh(skeleton_path)
        if len(bvh_motion) == 0:  # a skeleton without motion: FK and IK start from the rest pose
            warning = f"{shown_path(skeleton_path)}: the motion has no frames (Frames: 0); using the rest pose"
            return Inputs(bvh_skel, None, skeleton_path, skeleton_path, warning, bvh_motion.frame_time)
        return Inputs(bvh_skel, bvh_motion, skeleton_path, skeleton_path)
    if motion_path is not None and holds_skeleton(motion_path):
        kind = "a BVH" if is_bvh_path(motion_path) else "a glTF"
        raise IKViewerError(
            f"{shown_path(motion_path)}: {kind} file holds its own skeleton; give it alone, without an ASF"
        )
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
            raise IKViewerError(f"{shown_path(path)}: a rotation order and joint names apply to BVH output only")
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
        raise IKViewerError(f"{shown_path(amc_path)}: the motion has no frames, and an AMC file needs at least one")
    asf_text = format_asf(skel).encode("utf-8")
    with atomic_files(asf_path, amc_path) as (asf, amc):
        asf.write(asf_text)
        for chunk in iter_amc(skel, motion):
            amc.write(chunk.encode("utf-8"))


def check_outputs(
    outputs: Iterable[PathLike | None],
    inputs: Iterable[PathLike | None],
    *,
    replace_bin: bool = False,
    force_flag: str | None = None,
) -> None:
    """Refuse, before anything is written, an output that is one of the inputs, or two outputs that are one file.

    A ``.gltf`` output counts with the ``.bin`` written beside it, which must not be a file the
    user did not name (:func:`check_sidecars`, unless ``replace_bin``; ``force_flag``: the option
    that says so, named in the error). Files are compared
    with :func:`os.path.samefile` (hard links and symbolic links too), and by their
    resolved paths when the output does not exist yet.
    ``None`` entries (an option not given) are left out.

    Raises:
        IKViewerError: Naming both paths.
    """
    ins = [i for i in inputs if i is not None]
    named = [o for o in outputs if o is not None]
    outs = [p for o in named for p in output_paths(o)]  # a .gltf's .bin too
    for k, out in enumerate(outs):
        for i in ins:
            if same_file(out, i):
                raise IKViewerError(
                    f"{shown_path(out)}: is the input {shown_path(i)}; "
                    "refusing to overwrite an input (choose another name)"
                )
        for other in outs[:k]:
            if same_file(out, other):
                raise IKViewerError(
                    f"{shown_path(out)}: would be written twice (also as {shown_path(other)}); "
                    "refusing to lose one of them"
                )
    if not replace_bin:
        check_sidecars(named, force_flag)


def check_sidecars(outputs: Sequence[PathLike], force_flag: str | None = None) -> None:
    """Refuse ``.gltf`` outputs whose ``.bin`` is there and is not the buffer of the ``.gltf`` it replaces
    (no ``.gltf`` there, or one whose ``buffers`` name another file): a file the user never named.

    Raises:
        IKViewerError: Naming the first such ``.bin`` (and how many more), and ``force_flag`` if given.
    """
    unclaimed = [
        b
        for o in outputs
        if Path(o).suffix.lower() == ".gltf" and os.path.lexists(b := bin_path(o)) and not _buffer_of(o, b)
    ]
    if unclaimed:
        more = f" (and {len(unclaimed) - 1} more)" if len(unclaimed) > 1 else ""
        how = f"{force_flag} replaces it, or choose another name" if force_flag else "remove it or choose another name"
        raise IKViewerError(
            f"{shown_path(unclaimed[0])}: is there and is not the buffer of "
            f"{shown_path(unclaimed[0].with_suffix('.gltf'))}{more}; "
            f"refusing to replace a file that was not named ({how})"
        )


def _buffer_of(gltf: PathLike, sidecar: Path) -> bool:
    """True when the ``.gltf`` file there names ``sidecar`` as one of its buffers (so it was written with it)."""
    try:
        st = os.stat(gltf)
        if not_regular(st) is not None:
            return False
        with open(gltf, "rb") as f:
            document = json.loads(f.read())
    except (OSError, ValueError, RecursionError):
        return False
    buffers = document.get("buffers") if isinstance(document, dict) else None
    if not isinstance(buffers, list):
        return False
    uris = {unquote(b["uri"]) for b in buffers if isinstance(b, dict) and isinstance(b.get("uri"), str)}
    return sidecar.name in uris


def motion_format(path: PathLike, skel: Skeleton) -> str:
    """``"amc"``, ``"bvh"``, ``"glb"`` or ``"gltf"``: how :func:`write_motion` writes ``skel``'s motion to ``path``.

    Raises:
        IKViewerError: Another extension, or an AMC for a BVH skeleton.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".amc" and is_bvh_path(skel.path):
        raise IKViewerError(f"{shown_path(path)}: a BVH skeleton is saved as .bvh (`ik-viewer convert` writes ASF/AMC)")
    if suffix not in (".amc", ".bvh") + GLTF_SUFFIXES:
        raise IKViewerError(f"{shown_path(path)}: expected a .amc, .bvh, .glb or .gltf file name")
    return suffix[1:]
