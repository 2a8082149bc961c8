"""ik-viewer: inverse kinematics and motion editing for ASF/AMC and BVH motion-capture skeletons.

The public API is here (``docs/api.md`` shows it). The package is laid out as its
architecture (docs/ARCHITECTURE.md): ``model`` (skeleton, rotations, FK),
``formats`` (ASF, AMC, BVH, loading by extension), ``ik``, ``edit`` (the core:
numpy and the standard library only), then ``viewer``, then ``cli``.
"""

from .errors import BoneNameError, ChainError, IKViewerError, ParseError, SettingsError
from .formats.amc import format_amc, load_amc, write_amc
from .formats.asf import load_asf
from .formats.asf_write import write_asf
from .formats.bvh import load_bvh, to_acclaim, to_bvh, write_bvh
from .ik import (
    IKResult,
    IKSettings,
    OrientationGoal,
    PoleGoal,
    PositionGoal,
    build_chain,
    chain_start_bones,
    ik_jacobian,
    solve_ik,
    solve_ik_batch,
)
from .model.fk import BoneFrames, bone_frames, forward_kinematics
from .model.humanoid import metres_per_unit
from .model.skeleton import Bone, Motion, Pose, Skeleton

__version__ = "0.1.0"

__all__ = [
    "Bone",
    "BoneFrames",
    "BoneNameError",
    "ChainError",
    "IKResult",
    "IKSettings",
    "IKViewerError",
    "Motion",
    "OrientationGoal",
    "ParseError",
    "PoleGoal",
    "Pose",
    "PositionGoal",
    "SettingsError",
    "Skeleton",
    "bone_frames",
    "build_chain",
    "chain_start_bones",
    "format_amc",
    "forward_kinematics",
    "ik_jacobian",
    "load_amc",
    "load_asf",
    "load_bvh",
    "metres_per_unit",
    "solve_ik",
    "solve_ik_batch",
    "to_acclaim",
    "to_bvh",
    "write_amc",
    "write_asf",
    "write_bvh",
]
