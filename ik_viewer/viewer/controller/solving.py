"""Solving: the solver's settings, solving every frame or on request (Step, Solve), the status it reports."""

from __future__ import annotations

from dataclasses import replace

from ik_viewer import IKSettings, solve_ik
from ik_viewer.viewer import intents as it
from ik_viewer.viewer.state import PoseFrames, SolveStatus, ViewerState

from .host import Host
from .problem import goal_error, problem_key, solve_problem


def apply(c: Host, intent: it.Intent) -> bool:
    """Apply the intent if it is this area's; False if it is not."""
    s = c.state
    match intent:
        case it.SetSolver(settings):
            s.solver = settings
            s.needs_solve = True
        case it.SetSolveContinuously(on):
            s.solve_continuously = on
            s.needs_solve = on
        case it.StepSolver():
            solve(s, replace(s.solver, max_iterations=1), step=True)
        case it.Solve():
            solve(s, s.solver, fresh=True)
        case _:
            return False
    return True


def refresh_status(s: ViewerState) -> None:
    """Replace the status with the error measured now if the problem or the pose changed since it was made."""
    key = problem_key(s)
    if s.status.problem == key and s.status.pose is s.shown:
        return
    err = goal_error(s)
    ok = err < s.solver.epsilon
    s.status = SolveStatus(ok, 0, err, "converged" if ok else "not solved", (err,), key, s.shown)


def solve(s: ViewerState, settings: IKSettings, *, step: bool = False, fresh: bool = False) -> None:
    """Solver iterations from the current pose (warm start), added to the status of the current problem.

    Args:
        settings: The settings of this run (Step: one iteration).
        step: A Step: a run that did not finish reports ``"stepped"``.
        fresh: Start the status over from the pose shown (Solve).
    """
    refresh_status(s)
    before = s.status
    if fresh:
        before = SolveStatus(history=before.history[-1:], problem=before.problem)
    problem = solve_problem(s)
    result = solve_ik(
        s.skeleton,
        s.pose,
        problem.targets,
        orientations=problem.orientations or None,
        poles=problem.poles or None,
        stiffness=problem.stiffness or None,
        start=problem.start,
        locked=problem.locked,
        settings=settings,
    )
    s.shown = PoseFrames.of(s.skeleton, result.pose)
    reason = "stepped" if step and result.reason == "max_iterations" else result.reason
    s.status = SolveStatus(
        converged=result.converged,
        iterations=before.iterations + result.iterations,
        error=float(result.error),
        reason=reason,
        history=before.history + tuple(map(float, result.history)),
        problem=before.problem,
        pose=s.shown,
    )
    # Only an exhausted budget is worth another run next frame.
    s.needs_solve = result.reason == "max_iterations"
