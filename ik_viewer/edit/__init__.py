"""Motion editing: IK over whole clips (numpy and the standard library only).

* :func:`detect_contacts`: the planted spans of each foot point.
* :func:`clean_foot_skate`: pin the planted feet, solved for all frames at once.
* :func:`key_pose`: pose one frame with IK, the change faded over a window.
* :class:`MotionEdit`: the original motion and an ordered list of operations
  (:class:`CleanFeet`, :class:`KeyPose`), applied non-destructively; saved as
  JSON beside the AMC (:func:`edits_path`).
"""

from .contacts import DEFAULT_POINTS, Contacts, default_points, detect_contacts
from .falloff import FALLOFFS, falloff_weights
from .feet import CleanupReport, clean_foot_skate
from .keys import KeyResult, key_pose, solve_key
from .ops import CleanFeet, KeyPose
from .session import EditResult, MotionEdit, edits_path

__all__ = [
    "DEFAULT_POINTS",
    "FALLOFFS",
    "CleanFeet",
    "CleanupReport",
    "Contacts",
    "EditResult",
    "KeyPose",
    "KeyResult",
    "MotionEdit",
    "clean_foot_skate",
    "default_points",
    "detect_contacts",
    "edits_path",
    "falloff_weights",
    "key_pose",
    "solve_key",
]
