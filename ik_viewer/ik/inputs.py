"""Checks of a solve's inputs that are neither goals nor settings: effector weights."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError
from ik_viewer.model.skeleton import Skeleton

from .chain import Chain
from .settings import positive_value


def effector_weights(skel: Skeleton, chain: Chain, weights: Mapping[str, float] | None) -> NDArray[np.float64] | None:
    """Per effector, in the chain's order ``(k,)``; None for unit weights and for one effector
    (where a weight scales every term alike and changes nothing).

    Raises:
        BoneNameError: An unknown bone.
        IKViewerError: A weight on a bone without a target.
        SettingsError: A weight that is not a finite number > 0.
    """
    if not weights:
        return None
    w = [1.0] * len(chain.effectors)
    for n, v in weights.items():
        i = skel.index(n)
        if i not in chain.effectors:
            raise IKViewerError(f"weight given for {n!r}, which has no target")
        w[chain.effectors.index(i)] = positive_value("weight", n, v)
    return None if chain.serial else np.array(w)
