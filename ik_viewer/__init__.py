"""ik-viewer: inverse kinematics for Acclaim ASF/AMC motion-capture skeletons.

The core (this package minus ``ik_viewer.viewer``) imports only numpy and the
standard library.
"""

from .amc import format_amc, load_amc, write_amc
from .asf import load_asf
from .errors import BoneNameError, ChainError, IKViewerError, ParseError, SettingsError
from .fk import BoneFrames, bone_frames, forward_kinematics
from .ik import IKResult, IKSettings, build_chain, chain_start_bones, ik_jacobian, solve_ik, solve_ik_batch
from .skeleton import Bone, Motion, Pose, Skeleton, metres_per_unit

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
    "ParseError",
    "Pose",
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
    "metres_per_unit",
    "solve_ik",
    "solve_ik_batch",
    "write_amc",
]
