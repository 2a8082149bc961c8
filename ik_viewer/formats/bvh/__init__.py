"""Biovision Hierarchy (BVH) files: read, write, and convert to and from ASF/AMC.

* :func:`load_bvh` reads a file into the project's model (a :class:`Skeleton`
  and a :class:`Motion`), so FK and IK work on it as on an ASF skeleton.
* :func:`write_bvh` writes any skeleton and motion (ASF/AMC or BVH) as BVH, in
  any rotation order and with CMU or MotionBuilder joint names; :func:`to_bvh`
  is the same conversion in memory.
* :func:`to_acclaim` and :func:`write_asf` go the other way (the AMC with
  :func:`ik_viewer.write_amc`); the ASF writer lives beside the reader, in
  :mod:`ik_viewer.formats.asf_write`, and is re-exported here.
"""

from ik_viewer.formats.asf_write import format_asf, write_asf
from ik_viewer.model.euler import ORDERS, euler_angles, matrix_from_angles

from ._hierarchy import PositionRuleWarning
from ._read import MultipleRootsWarning, frame_time_line, load_bvh
from ._write import format_bvh, frame_time_of, to_bvh, write_bvh
from .acclaim import to_acclaim
from .names import MOTIONBUILDER_NAMES

__all__ = [
    "MOTIONBUILDER_NAMES",
    "ORDERS",
    "MultipleRootsWarning",
    "PositionRuleWarning",
    "euler_angles",
    "format_asf",
    "format_bvh",
    "frame_time_line",
    "frame_time_of",
    "load_bvh",
    "matrix_from_angles",
    "to_acclaim",
    "to_bvh",
    "write_asf",
    "write_bvh",
]
