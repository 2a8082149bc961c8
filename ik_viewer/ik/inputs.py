"""Checks of a solve's inputs that are not goals: settings with overrides, effector weights."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields, replace
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ik_viewer.errors import IKViewerError, SettingsError
from ik_viewer.model.skeleton import Skeleton

from .chain import Chain
from .settings import IKSettings, positive_value

_DEFAULT = IKSettings()
_FIELDS = frozenset(f.name for f in fields(IKSettings))


def settings_with(settings: IKSettings | None, overrides: Mapping[str, Any]) -> IKSettings:
    """``settings`` (default ``IKSettings()``) with the overrides that are not None.

    Raises:
        SettingsError: An unknown setting, or a value out of range.
    """
    base = _DEFAULT if settings is None else settings
    if not overrides:
        return base
    unknown = sorted(set(overrides) - _FIELDS)
    if unknown:
        raise SettingsError(
            f"unknown solver setting {unknown[0]!r}; settings are: {', '.join(f.name for f in fields(IKSettings))}"
        )
    given = tuple((k, v) for k, v in overrides.items() if v is not None and getattr(base, k) != v)
    if not given:
        return base
    try:
        return replaced(base, given)
    except TypeError:  # an unhashable value: let validation report it
        return replace(base, **dict(given))


@lru_cache(maxsize=64)
def replaced(base: IKSettings, given: tuple[tuple[str, Any], ...]) -> IKSettings:
    """``replace(base, **given)``, cached: a viewer passes the same overrides every frame."""
    return replace(base, **dict(given))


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
