"""The keyword front of the solvers: keywords turned into typed goals and settings, in one place.

A solve takes its goals as goal objects (:class:`~ik_viewer.ik.goals.PositionGoal`,
:class:`~ik_viewer.ik.goals.OrientationGoal`, :class:`~ik_viewer.ik.goals.PoleGoal`) and its
settings as one :class:`~ik_viewer.ik.settings.IKSettings`, as mink takes tasks and a
configuration. The keywords the solvers also take (``targets={bone: (x, y, z)}``,
``orientations={bone: R}``, ``poles={bone: (x, y, z)}``, and :class:`~ik_viewer.ik.settings.IKSettings`
fields such as ``method=`` or ``restarts=`` as overrides) are adapted here, by
:func:`from_keywords`, and nowhere else. (``start``, ``locked``, ``weights`` and ``stiffness`` say
which chain moves and how: they are the chain's, not goals.)
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import fields, replace
from functools import lru_cache
from types import MappingProxyType
from typing import Any, NamedTuple

from numpy.typing import ArrayLike

from ik_viewer.errors import IKViewerError, SettingsError

from .goals import Goal, OrientationGoal, PoleGoal, PositionGoal
from .settings import IKSettings

NO_OVERRIDES: Mapping[str, Any] = MappingProxyType({})


class Problem(NamedTuple):
    """What the keywords of a solve say: its goals and its settings.

    Attributes:
        goals: The goals, in the order given (``targets``, then orientations, then poles).
        settings: The settings, overrides applied.
    """

    goals: tuple[Goal, ...]
    settings: IKSettings


def from_keywords(
    targets: Mapping[str, ArrayLike] | Iterable[Goal],
    orientations: Mapping[str, ArrayLike] | None = None,
    poles: Mapping[str, ArrayLike] | None = None,
    settings: IKSettings | None = None,
    overrides: Mapping[str, Any] = NO_OVERRIDES,
) -> Problem:
    """The goals and settings of a solver's keywords (:func:`goals_of`, :func:`settings_with`).

    Args:
        targets: Goal objects, or ``{bone: (x, y, z)}`` position goals (``(L, 3)`` per lane for
            :func:`~ik_viewer.ik.batch.solve_ik_lanes`).
        orientations: ``{bone: R_world_target (3, 3)}``, orientation goals added after ``targets``.
        poles: ``{bone: (x, y, z)}``, pole goals added after those.
        settings: Base settings (default ``IKSettings()``).
        overrides: :class:`~ik_viewer.ik.settings.IKSettings` fields replacing those of
            ``settings`` (None keeps the setting).

    Raises:
        IKViewerError: A goal of another type, or a target or orientation that is not valid.
        SettingsError: An unknown setting, or a value out of range.
    """
    return Problem(goals_of(targets, orientations, poles), settings_with(settings, overrides))


def goals_of(
    targets: Mapping[str, ArrayLike] | Iterable[Goal],
    orientations: Mapping[str, ArrayLike] | None = None,
    poles: Mapping[str, ArrayLike] | None = None,
) -> tuple[Goal, ...]:
    """The goals of ``solve_ik``'s arguments: ``targets`` as goals (or ``{bone: (x, y, z)}``), then
    ``{bone: R}`` orientations and ``{bone: (x, y, z)}`` poles, in that order."""
    if type(targets) is dict or isinstance(targets, Mapping):
        out: list[Goal] = [PositionGoal(n, v) for n, v in targets.items()]
    else:
        out = list(targets)
        for g in out:
            if not isinstance(g, (PositionGoal, OrientationGoal, PoleGoal)):
                raise IKViewerError(
                    f"a goal must be a PositionGoal, OrientationGoal or PoleGoal (or targets a mapping), got {g!r}"
                )
    if orientations:
        out += [OrientationGoal(n, R) for n, R in orientations.items()]
    if poles:
        out += [PoleGoal(n, c) for n, c in poles.items()]
    return tuple(out)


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
