"""Joint names for BVH files written from CMU skeletons.

:data:`MOTIONBUILDER_NAMES` maps the CMU ASF bone names to the MotionBuilder
names of the widely used third-party BVH conversion of the CMU database (the
one ``cmu_12_01_walk.bvh`` in the samples comes from). Each BVH joint is the
start of the CMU bone of the same row: ``LeftUpLeg`` is where ``lfemur``
starts, ``Spine1`` where ``thorax`` starts, ``LeftHand`` where ``lwrist``
starts, and ``LeftFingerBase`` where ``lhand`` starts.
"""

from __future__ import annotations

from collections.abc import Mapping

from ik_viewer.errors import IKViewerError

MOTIONBUILDER_NAMES: Mapping[str, str] = {
    "root": "Hips",
    "lhipjoint": "LHipJoint",
    "lfemur": "LeftUpLeg",
    "ltibia": "LeftLeg",
    "lfoot": "LeftFoot",
    "ltoes": "LeftToeBase",
    "rhipjoint": "RHipJoint",
    "rfemur": "RightUpLeg",
    "rtibia": "RightLeg",
    "rfoot": "RightFoot",
    "rtoes": "RightToeBase",
    "lowerback": "LowerBack",
    "upperback": "Spine",
    "thorax": "Spine1",
    "lowerneck": "Neck",
    "upperneck": "Neck1",
    "head": "Head",
    "lclavicle": "LeftShoulder",
    "lhumerus": "LeftArm",
    "lradius": "LeftForeArm",
    "lwrist": "LeftHand",
    "lhand": "LeftFingerBase",
    "lfingers": "LeftHandIndex1",
    "lthumb": "LThumb",
    "rclavicle": "RightShoulder",
    "rhumerus": "RightArm",
    "rradius": "RightForeArm",
    "rwrist": "RightHand",
    "rhand": "RightFingerBase",
    "rfingers": "RightHandIndex1",
    "rthumb": "RThumb",
}

#: Named tables for ``names=`` of the writers.
NAME_TABLES: Mapping[str, Mapping[str, str]] = {"motionbuilder": MOTIONBUILDER_NAMES}


def name_table(names: str | Mapping[str, str] | None) -> dict[str, str]:
    """``{lower-case bone name: new name}`` for a writer's ``names`` argument.

    Args:
        names: None (names as written), a table name (``"motionbuilder"``), or a
            mapping ``{bone name: joint name}`` (bone names in any case).
    """
    if names is None:
        return {}
    if isinstance(names, str):
        table = NAME_TABLES.get(names.lower())
        if table is None:
            raise IKViewerError(f"unknown joint name table {names!r}; known: {', '.join(NAME_TABLES)}")
        names = table
    return {str(k).lower(): str(v) for k, v in names.items()}
