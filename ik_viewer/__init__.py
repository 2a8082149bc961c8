"""ik-viewer: inverse kinematics for Acclaim ASF/AMC motion-capture skeletons.

The core (this package minus ``ik_viewer.viewer``) imports only numpy and the
standard library.
"""

from .amc import format_amc, load_amc, write_amc
from .asf import load_asf
from .errors import BoneNameError, ChainError, IKViewerError, ParseError, SettingsError
from .fk import BoneFrames, bone_frames, forward_kinematics
from .skeleton import Bone, Motion, Pose, Skeleton, metres_per_unit

__version__ = "0.1.0"

__all__ = [
    "Bone",
    "BoneFrames",
    "BoneNameError",
    "ChainError",
    "IKViewerError",
    "Motion",
    "ParseError",
    "Pose",
    "SettingsError",
    "Skeleton",
    "bone_frames",
    "format_amc",
    "forward_kinematics",
    "load_amc",
    "load_asf",
    "metres_per_unit",
    "write_amc",
]
