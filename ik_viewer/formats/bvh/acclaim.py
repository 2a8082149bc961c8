"""BVH → ASF/AMC: a skeleton renamed so that an ASF/AMC pair can hold it.

The writer is :mod:`ik_viewer.formats.asf_write` (beside the ASF reader)::

    skel, motion = load_bvh("walk.bvh")
    asf_skel = to_acclaim(skel)
    write_asf("walk.asf", asf_skel)
    write_amc("walk.amc", asf_skel, motion)
"""

from __future__ import annotations

from dataclasses import replace

from ik_viewer.formats.asf_write import asf_name
from ik_viewer.model.skeleton import Skeleton

from ._hierarchy import unique_name


def to_acclaim(skel: Skeleton) -> Skeleton:
    """The same skeleton with names an ASF/AMC pair can hold.

    The root is named ``root`` (ASF calls it that); a name with white space,
    ``( ) , #`` or a leading ``:`` gets ``_`` there; a name that would clash
    (case-insensitively) with one before it gets ``_2``, ``_3``... Bones, DOFs
    and the pose layout are unchanged, so a motion of ``skel`` is a motion of
    the result.
    """
    taken: dict[str, int] = {}
    bones = [replace(skel.bones[0], name=unique_name("root", taken))]
    bones += [replace(b, name=unique_name(asf_name(b.name), taken)) for b in skel.bones[1:]]
    return replace(skel, bones=tuple(bones), path="")  # no longer the BVH file's (write_motion reads the suffix)
