"""IK and FK against the compiled peers: Pinocchio and MuJoCo (and mink), on the same models.

A script, not a test: ``python benchmarks/bench_peers.py [--quick] [--rounds R] [--n-reach N]``.
The peers are the project's ``bench`` extra (``pip install -e .[bench]``: ``pin``, ``mujoco``,
``mink``); a missing one is skipped.

The models are built from the skeleton (its chain slots: ``K_b``, the rest offsets, the rotation
tokens; see :mod:`ik_viewer.ik.chain`): one revolute joint per rotation token, one prismatic joint
per translation token, a Pinocchio frame / MuJoCo site at every bone's end. Before anything is
timed, each model's FK and Jacobian are checked equal to the project's (1e-9 file units) at random
poses; a model that differs stops the run.

* the whole skeleton (CMU ``07-walk.asf``, else the bundled humanoid): single-pose FK of every
  bone's end point (peers: the points copied out into one array), whole-clip FK (the clip tiled to
  ``--frames`` frames; peers: a loop over the frames, copied out);
* its chain ``lowerback -> rfingers`` (19 DOFs): the chain's FK and Jacobian, the reach (targets
  from random in-limit poses, solved from the rest pose, tolerance 1e-3: success, iterations,
  limits broken), the drag (a 300-step target path solved warm);
* a generated 300-DOF serial chain: one iteration (20 per solve, step 0.1, no early exit).

The peers' solves are the plain damped least squares of their documentation, with the project's
damping rule (``λ = damping·|e|``), step, per-DOF step cap and tolerance, the joints clipped to
their limits after each step; mink solves its QP (``daqp``) with a configuration limit. The
project's solve is its default one (stiff spine, mid-range pull, line search, re-seeding).

Every figure is the median of interleaved rounds (each round runs every implementation in turn,
the order rotating), with the spread of the rounds' medians ``[min–max]``; ratios are the
project's over the peer's, so below 1 is faster. The machine is shared: absolute times are noisy.
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from bench_ik import random_chain_pose, synthetic_asf

from ik_viewer import IKSettings, Motion, Pose, Skeleton, build_chain, forward_kinematics, load_amc, load_asf, solve_ik
from ik_viewer.ik import chain_jacobian
from ik_viewer.ik.chain import Chain
from ik_viewer.model.fk import bone_frames
from ik_viewer.resources import default_skeleton_path, samples_dir

Array = np.ndarray
TOLERANCE = 1e-9  # FK and Jacobian agreement before timing, file units
EPSILON = 1e-3  # the reach's tolerance, file units
DEFAULTS = IKSettings()

# --------------------------------------------------------------------------- the models


@dataclass(frozen=True)
class Joint:
    """One DOF: ``kind`` ``"hinge"`` or ``"slide"`` about/along ``axis`` (the body's frame); ``dof`` its pose index."""

    kind: str
    axis: tuple[float, float, float]
    dof: int
    lower: float
    upper: float


@dataclass(frozen=True)
class Body:
    """One bone: placed at ``(R, t)`` in its parent's frame after the parent's joints (parent -1: the
    world), then its joints in order (the first nearest the parent); ``site`` its end point in its
    frame after its joints."""

    name: str
    bone: int
    parent: int
    R: Array
    t: Array
    joints: tuple[Joint, ...]
    site: Array


def tree_of(chain: Chain, values: Sequence[float]) -> list[Body]:
    """The chain's bones as bodies (the fixed bones above its start folded into the first one's
    placement from ``values``). ``T_b = F_parent K_b R_k ⋯ R_1``: the body is placed by ``K_b`` at
    the parent's end, its joints are the rotation tokens last first; a root's translation tokens
    come first, along the world axes (rows of ``K_root = C_root`` in its frame)."""
    skel = chain.skeleton
    lower, upper = skel.lower_limits(), skel.upper_limits()
    base = chain.base_frame(list(values))
    F, E = np.array(base[:9]).reshape(3, 3), np.array(base[9:])
    out: list[Body] = []
    for slot in chain.slots:
        if slot.l_dof >= 0 or (not slot.is_root and max(slot.t_dofs) >= 0):
            raise SystemExit("bench_peers: stretch and bone translation DOFs are not modelled")
        K = np.array(slot.K).reshape(3, 3)
        joints: list[Joint] = []
        if slot.parent < 0:
            R, t = F @ K, E.copy()
        else:
            p = chain.slots[slot.parent]
            R, t = K, np.array(p.v_axis) * p.length
        if slot.is_root:
            for axis, dof in enumerate(slot.t_dofs):
                if dof >= 0 and slot.t_vars[axis] >= 0 and slot.t_vars[axis] < chain.n_columns:
                    joints.append(Joint("slide", tuple(K[axis]), dof, float(lower[dof]), float(upper[dof])))  # type: ignore[arg-type]
        for dof, axis in zip(reversed(slot.rot_dofs), reversed(slot.rot_axes), strict=True):
            e = [0.0, 0.0, 0.0]
            e[axis] = 1.0
            joints.append(Joint("hinge", tuple(e), dof, float(lower[dof]), float(upper[dof])))  # type: ignore[arg-type]
        name = skel.bones[slot.bone].name
        out.append(Body(name, slot.bone, slot.parent, R, t, tuple(joints), np.array(slot.v_axis) * slot.length))
    return out


def whole_chain(skel: Skeleton) -> Chain:
    """Every bone, the root's translation free: the chain to the leaves from the root."""
    leaves = [b.name for b in skel.bones if not skel.children(b.index)]
    return build_chain(skel, leaves, None, root_translation=True)


class PinModel:
    """The bodies as a Pinocchio model: a joint per DOF, an operational frame at every end point."""

    def __init__(self, bodies: list[Body]) -> None:
        import pinocchio as pin

        self.pin = pin
        model = pin.Model()
        last: list[int] = []  # per body: the pinocchio joint its frame moves with
        pending: list[Any] = []  # per body: its frame's placement relative to that joint
        self.dofs: list[int] = []
        self.frames: list[int] = []
        for b in bodies:
            if b.parent < 0:
                j, M = 0, pin.SE3(b.R, b.t)
            else:
                j, M = last[b.parent], pending[b.parent] * pin.SE3(b.R, b.t)
            for jt in b.joints:
                if jt.kind == "hinge":
                    jm = (pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ)[jt.axis.index(1.0)]()
                else:
                    jm = pin.JointModelPrismaticUnaligned(np.array(jt.axis))
                big = np.array([1e3])
                lo = np.array([jt.lower if math.isfinite(jt.lower) else -1e10])
                hi = np.array([jt.upper if math.isfinite(jt.upper) else 1e10])
                j = model.addJoint(j, jm, M, f"d{jt.dof}", big, big, lo, hi)
                self.dofs.append(jt.dof)
                M = pin.SE3.Identity()
            last.append(j)
            pending.append(M)
            self.frames.append(
                model.addFrame(pin.Frame(b.name, j, M * pin.SE3(np.eye(3), b.site), pin.FrameType.OP_FRAME))
            )
        self.model, self.data = model, model.createData()
        self.q_of = np.array(self.dofs)  # pose index of each q entry (addJoint order is q order)
        self.lower = model.lowerPositionLimit.copy()
        self.upper = model.upperPositionLimit.copy()

    def points(self, q: Array) -> Array:
        """FK of one pose, every frame's point copied out ``(n_bodies, 3)``."""
        pin, data = self.pin, self.data
        pin.framesForwardKinematics(self.model, data, q)
        oMf = data.oMf
        return np.array([oMf[f].translation for f in self.frames])

    def point_jacobian(self, q: Array, body: int) -> tuple[Array, Array]:
        """The end point of ``body`` and its position Jacobian ``(3, nq)``."""
        pin = self.pin
        f = self.frames[body]
        J = pin.computeFrameJacobian(self.model, self.data, q, f, pin.LOCAL_WORLD_ALIGNED)
        return self.data.oMf[f].translation, J[:3]


class MjModel:
    """The bodies as a MuJoCo model (MJCF): a body per bone with its joints, a site at its end point."""

    def __init__(self, bodies: list[Body]) -> None:
        import mujoco

        self.mj = mujoco
        children: dict[int, list[int]] = {}
        for i, b in enumerate(bodies):
            children.setdefault(b.parent, []).append(i)

        def f(x: Sequence[float]) -> str:
            return " ".join(repr(float(v)) for v in x)

        def emit(i: int, depth: int) -> list[str]:
            b = bodies[i]
            quat = np.zeros(4)
            mujoco.mju_mat2Quat(quat, np.ascontiguousarray(b.R).reshape(-1))
            pad = "  " * depth
            lines = [f'{pad}<body name="{b.name}" pos="{f(b.t)}" quat="{f(quat)}">']
            lines.append(f'{pad}  <inertial pos="0 0 0" mass="1" diaginertia="1 1 1"/>')
            for jt in b.joints:
                rng = ""
                if math.isfinite(jt.lower) and math.isfinite(jt.upper):
                    rng = f' limited="true" range="{jt.lower!r} {jt.upper!r}"'
                lines.append(f'{pad}  <joint name="d{jt.dof}" type="{jt.kind}" axis="{f(jt.axis)}"{rng}/>')
            lines.append(f'{pad}  <site name="{b.name}" pos="{f(b.site)}"/>')
            for c in children.get(i, []):
                lines += emit(c, depth + 1)
            lines.append(f"{pad}</body>")
            return lines

        body_lines = [line for r in children.get(-1, []) for line in emit(r, 2)]
        xml = "\n".join(
            [
                '<mujoco model="ik-viewer">',
                '  <compiler angle="radian"/>',
                "  <worldbody>",
                *body_lines,
                "  </worldbody>",
                "</mujoco>",
            ]
        )
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        dof_of = {m.joint(j).name: int(m.jnt_qposadr[j]) for j in range(m.njnt)}
        self.q_of = np.zeros(m.nq, dtype=np.int64)
        for name, adr in dof_of.items():
            self.q_of[adr] = int(name[1:])
        self.sites = [m.site(b.name).id for b in bodies]
        lo = np.full(m.nq, -np.inf)
        hi = np.full(m.nq, np.inf)
        for j in range(m.njnt):
            if m.jnt_limited[j]:
                lo[m.jnt_qposadr[j]], hi[m.jnt_qposadr[j]] = m.jnt_range[j]
        self.lower, self.upper = lo, hi
        self.jacp = np.zeros((3, m.nv))

    def points(self, q: Array) -> Array:
        """FK of one pose, every site's point copied out ``(n_bodies, 3)``."""
        d = self.data
        d.qpos[:] = q
        self.mj.mj_kinematics(self.model, d)
        return d.site_xpos.copy()

    def point_jacobian(self, q: Array, body: int) -> tuple[Array, Array]:
        """The end point of ``body`` and its position Jacobian ``(3, nv)`` (kinematics, then
        ``mj_comPos`` and ``mj_jacSite``, as mink's configuration update does)."""
        mj, m, d = self.mj, self.model, self.data
        d.qpos[:] = q
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        s = self.sites[body]
        mj.mj_jacSite(m, d, self.jacp, None, s)
        return d.site_xpos[s].copy(), self.jacp


# --------------------------------------------------------------------------- the peers' solves


def dls_solve(
    point_jacobian: Callable[[Array], tuple[Array, Array]],
    q0: Array,
    target: Array,
    lower: Array,
    upper: Array,
    *,
    max_iterations: int = DEFAULTS.max_iterations,
    step: float = DEFAULTS.step,
    epsilon: float = EPSILON,
) -> tuple[Array, int, bool]:
    """The documentation's damped least squares: ``Δq = Jᵀ(JJᵀ + λ²I)⁻¹e``, ``λ = damping·|e|``, the
    step scaled so no DOF moves more than ``max_joint_step``, the joints clipped to their limits.
    Returns ``(q, iterations, converged)``."""
    damping, cap = DEFAULTS.damping, DEFAULTS.max_joint_step
    eye = np.eye(3)
    q = q0.copy()
    for it in range(max_iterations + 1):
        p, J = point_jacobian(q)
        e = target - p
        err = math.sqrt(float(e @ e))
        if err < epsilon:
            return q, it, True
        if it == max_iterations:
            break
        lam = damping * err
        d = J.T @ np.linalg.solve(J @ J.T + (lam * lam) * eye, e)
        scale = min(step, cap / max(float(np.max(np.abs(d))), 1e-300))
        q = np.clip(q + scale * d, lower, upper)
    return q, max_iterations, False


class MinkSolver:
    """mink's differential IK on the MuJoCo model: a position-only frame task, a configuration limit,
    ``daqp``; one QP a step (``dt`` 1), until the site is within the tolerance."""

    def __init__(self, mjm: MjModel, site: str) -> None:
        import mink

        self.mink, self.mjm, self.site = mink, mjm, site
        self.config = mink.Configuration(mjm.model)
        self.task = mink.FrameTask(site, "site", position_cost=1.0, orientation_cost=0.0, lm_damping=0.0)
        self.limits = [mink.ConfigurationLimit(mjm.model)]

    def solve(self, q0: Array, target: Array, max_iterations: int = DEFAULTS.max_iterations) -> tuple[Array, int, bool]:
        mink, config = self.mink, self.config
        config.update(q0)
        self.task.set_target(mink.SE3.from_translation(target))
        for it in range(max_iterations + 1):
            p = config.get_transform_frame_to_world(self.site, "site").translation()
            if float(np.linalg.norm(target - p)) < EPSILON:
                return config.q.copy(), it, True
            if it == max_iterations:
                break
            v = mink.solve_ik(config, [self.task], 1.0, "daqp", damping=1e-3, limits=self.limits)
            config.integrate_inplace(v, 1.0)
        return config.q.copy(), max_iterations, False


# --------------------------------------------------------------------------- timing


@dataclass
class Timed:
    """Per implementation, the per-item times of each round (seconds)."""

    rounds: list[list[float]]

    @property
    def median(self) -> float:
        return statistics.median(statistics.median(r) for r in self.rounds)

    def spread(self) -> tuple[float, float]:
        meds = [statistics.median(r) for r in self.rounds]
        return min(meds), max(meds)


def interleaved(fns: dict[str, Callable[[int], None]], n_items: int, rounds: int) -> dict[str, Timed]:
    """Each round, every ``fn(i)`` for ``i < n_items`` timed one by one, implementation after
    implementation (the order rotating from round to round); one warm-up item each first."""
    names = list(fns)
    for f in fns.values():
        f(0)
    out = {n: Timed([]) for n in names}
    for r in range(rounds):
        order = names[r % len(names) :] + names[: r % len(names)]
        for n in order:
            f, times = fns[n], []
            for i in range(n_items):
                t0 = time.perf_counter()
                f(i)
                times.append(time.perf_counter() - t0)
            out[n].rounds.append(times)
    return out


def fmt(seconds: float) -> str:
    if seconds >= 1e-3:
        return f"{seconds * 1e3:.3f} ms"
    return f"{seconds * 1e6:.1f} µs"


def report(title: str, timed: dict[str, Timed], ours: str, extra: dict[str, str] | None = None) -> None:
    print(f"\n{title}")
    base = timed[ours].median
    for name, t in timed.items():
        lo, hi = t.spread()
        ratio = "" if name == ours else f"   ik-viewer/this {base / t.median:6.2f}x"
        note = f"   {extra[name]}" if extra and name in extra else ""
        print(f"  {name:<34s} {fmt(t.median):>10s}  [{fmt(lo)}–{fmt(hi)}]{ratio}{note}")


# (the done-when item, its verdict and the figure measured)
DONE: list[tuple[str, str]] = []


def done(what: str, ok: bool, detail: str) -> None:
    DONE.append((what, f"{'met' if ok else 'MISSED'}: {detail}"))


# --------------------------------------------------------------------------- checks


def check(label: str, got: Array, want: Array) -> float:
    dev = float(np.max(np.abs(np.asarray(got) - np.asarray(want))))
    if not dev <= TOLERANCE:
        raise SystemExit(f"bench_peers: {label} differs from the project's by {dev:.3g} (> {TOLERANCE:g}): stopping")
    return dev


def check_whole(skel: Skeleton, bodies: list[Body], peers: dict[str, Any], rng: np.random.Generator) -> None:
    order = [b.bone for b in bodies]
    worst = dict.fromkeys(peers, 0.0)
    for _ in range(20):
        v = skel.rest_pose().values + rng.normal(0.0, 0.5, skel.n_dofs) * skel.rotation_mask()
        v = v + rng.normal(0.0, 5.0, skel.n_dofs) * ~skel.rotation_mask()
        want = forward_kinematics(skel, Pose(v))[order]
        for name, peer in peers.items():
            worst[name] = max(worst[name], check(f"{name} FK", peer.points(v[peer.q_of]), want))
    print(
        "  FK of every bone's end point, 20 random poses, largest deviation: "
        + ", ".join(f"{n} {d:.1e}" for n, d in worst.items())
    )


def check_chain(chain: Chain, peers: dict[str, Any], rng: np.random.Generator, label: str) -> None:
    skel = chain.skeleton
    worst = dict.fromkeys(peers, 0.0)
    backend = "numpy" if chain.use_numpy() else "python"
    for _ in range(10):
        v = random_chain_pose(skel, chain, rng).values
        p, J = chain_jacobian(chain, v, backend)
        for name, peer in peers.items():
            col = column_order(chain, peer.q_of)
            pp, Jp = peer.point_jacobian(v[peer.q_of], len(chain.slots) - 1)
            worst[name] = max(worst[name], check(f"{name} point", pp, p[0]), check(f"{name} Jacobian", Jp, J[:, col]))
    print(
        f"  {label}: end point and Jacobian, 10 random poses, largest deviation: "
        + ", ".join(f"{n} {d:.1e}" for n, d in worst.items())
    )


def column_order(chain: Chain, q_of: Array) -> Array:
    """Per peer q entry, the chain's column of the same DOF."""
    col_of = {int(d): c for c, d in enumerate(chain.dofs)}
    return np.array([col_of[int(d)] for d in q_of])


# --------------------------------------------------------------------------- the tasks


def bench_fk(skel: Skeleton, clip: Array, peers: dict[str, Any], rounds: int, rng: np.random.Generator) -> None:
    n = 200
    poses = [Pose(clip[i]) for i in rng.integers(0, len(clip), n)]
    fns: dict[str, Callable[[int], None]] = {
        "ik-viewer forward_kinematics": lambda i: forward_kinematics(skel, poses[i]),
        "ik-viewer bone_frames": lambda i: bone_frames(skel, poses[i].values),
    }
    for name, peer in peers.items():
        fns[f"{name} (points copied out)"] = lambda i, p=peer: p.points(poses[i].values[p.q_of])
    t = interleaved(fns, n, rounds)
    report(
        f"single-pose FK: {len(skel.bones)} end points, per pose ({n} poses a round, {rounds} rounds)",
        t,
        "ik-viewer forward_kinematics",
    )
    if "Pinocchio" in peers:
        r = t["ik-viewer forward_kinematics"].median / t["Pinocchio (points copied out)"].median
        done("single-pose FK <= 1.5x Pinocchio's with copy-out", r <= 1.5, f"{r:.2f}x")

    motion = Motion(clip, np.arange(1, len(clip) + 1))

    def peer_clip(peer: Any) -> Callable[[int], None]:
        def run(_: int) -> None:
            Q = clip[:, peer.q_of]
            out = np.empty((len(Q), len(skel.bones), 3))
            for f in range(len(Q)):
                out[f] = peer.points(Q[f])

        return run

    fns = {"ik-viewer forward_kinematics": lambda _: forward_kinematics(skel, motion)}
    for name, peer in peers.items():
        fns[f"{name} loop (copied out)"] = peer_clip(peer)
    t = interleaved(fns, 1, max(3, rounds))
    report(
        f"whole-clip FK: {len(clip)} frames x {len(skel.bones)} end points, per clip", t, "ik-viewer forward_kinematics"
    )
    if "Pinocchio" in peers:
        r = t["ik-viewer forward_kinematics"].median / t["Pinocchio loop (copied out)"].median
        done("whole-clip FK at least as fast as Pinocchio's loop with copy-out", r <= 1.0, f"{r:.2f}x")


def bench_jacobian(chain: Chain, peers: dict[str, Any], rounds: int, rng: np.random.Generator) -> None:
    skel = chain.skeleton
    n = 200
    poses = [random_chain_pose(skel, chain, rng).values for _ in range(n)]
    kern = chain.python_kernel()
    fns: dict[str, Callable[[int], None]] = {
        "ik-viewer chain_jacobian": lambda i: chain_jacobian(chain, poses[i]),
    }

    def kernel_call(i: int) -> None:
        lst = poses[i].tolist()
        kern([lst[j] for j in chain.var_dofs], chain.base_frame(lst), lst, True)

    fns["ik-viewer generated kernel"] = kernel_call
    last = len(chain.slots) - 1
    for name, peer in peers.items():
        fns[f"{name} point and Jacobian"] = lambda i, p=peer: p.point_jacobian(poses[i][p.q_of], last)
    t = interleaved(fns, n, rounds)
    report(f"chain FK and Jacobian: {chain.n_columns} DOFs, one effector, per pose", t, "ik-viewer chain_jacobian")


@dataclass
class Outcome:
    converged: int = 0
    iterations: list[int] | None = None
    broken: int = 0

    def text(self, n: int) -> str:
        its = self.iterations or [0]
        return (
            f"success {100 * self.converged / n:5.1f} %, iterations median {statistics.median(its):g} "
            f"mean {np.mean(its):.1f}, limits broken {self.broken}"
        )


def bench_reach(
    chain: Chain,
    peers: dict[str, Any],
    mink: MinkSolver | None,
    n: int,
    n_mink: int,
    rounds: int,
    rng: np.random.Generator,
) -> None:
    skel = chain.skeleton
    eff = skel.bones[chain.effectors[0]].name
    start = skel.bones[chain.start].name
    rest = skel.rest_pose()
    targets = [forward_kinematics(skel, random_chain_pose(skel, chain, rng))[chain.effectors[0]] for _ in range(n)]
    lo, hi = skel.lower_limits(), skel.upper_limits()
    outcomes: dict[str, Outcome] = {}

    def ours(i: int) -> None:
        r = solve_ik(skel, rest, {eff: targets[i]}, start=start, epsilon=EPSILON)
        o = outcomes.setdefault("ik-viewer solve_ik", Outcome(iterations=[]))
        if len(o.iterations) < n:  # type: ignore[arg-type]
            o.converged += r.converged
            o.iterations.append(r.iterations)  # type: ignore[union-attr]
            v = r.pose.values[chain.dofs]
            o.broken += int(np.any(v < lo[chain.dofs] - 1e-12) | np.any(v > hi[chain.dofs] + 1e-12))

    def peer_solve(name: str, peer: Any) -> Callable[[int], None]:
        q0 = rest.values[peer.q_of]
        last = len(chain.slots) - 1

        def run(i: int) -> None:
            q, its, ok = dls_solve(lambda q: peer.point_jacobian(q, last), q0, targets[i], peer.lower, peer.upper)
            o = outcomes.setdefault(name, Outcome(iterations=[]))
            if len(o.iterations) < n:  # type: ignore[arg-type]
                o.converged += ok
                o.iterations.append(its)  # type: ignore[union-attr]
                o.broken += int(np.any(q < peer.lower - 1e-12) | np.any(q > peer.upper + 1e-12))

        return run

    fns: dict[str, Callable[[int], None]] = {"ik-viewer solve_ik": ours}
    for name, peer in peers.items():
        fns[f"{name} damped loop"] = peer_solve(f"{name} damped loop", peer)
    t = interleaved(fns, n, rounds)
    extra = {k: o.text(n) for k, o in outcomes.items()}
    report(
        f"reach: {chain.n_columns} DOFs, {n} targets from the rest pose, tolerance {EPSILON:g}, per solve",
        t,
        "ik-viewer solve_ik",
        extra,
    )
    if mink is not None and n_mink > 0:
        mj = peers["MuJoCo"]
        q0 = rest.values[mj.q_of]
        o = Outcome(iterations=[])
        times = []
        for i in range(min(n, n_mink)):
            t0 = time.perf_counter()
            q, its, ok = mink.solve(q0, targets[i])
            times.append(time.perf_counter() - t0)
            o.converged += ok
            o.iterations.append(its)  # type: ignore[union-attr]
            o.broken += int(np.any(q < mj.lower - 1e-9) | np.any(q > mj.upper + 1e-9))
        print(f"  mink (first {len(times)} targets, one round): {fmt(statistics.median(times))}   {o.text(len(times))}")
    ours_o = outcomes["ik-viewer solve_ik"]
    for name, peer_t in t.items():
        if name.startswith("ik-viewer"):
            continue
        if name == "MuJoCo damped loop":
            r = t["ik-viewer solve_ik"].median / peer_t.median
            ok = r <= 1.0 and ours_o.converged == n and ours_o.broken == 0
            done(
                "reach solve no slower than the plain MuJoCo loop, every target, no limit broken",
                ok,
                f"{r:.2f}x, success {100 * ours_o.converged / n:.1f} %, limits broken {ours_o.broken}",
            )


def bench_drag(chain: Chain, peers: dict[str, Any], rounds: int, rng: np.random.Generator) -> None:
    skel = chain.skeleton
    eff = skel.bones[chain.effectors[0]].name
    start = skel.bones[chain.start].name
    a = random_chain_pose(skel, chain, rng).values
    b = random_chain_pose(skel, chain, rng).values
    n = 300
    path = []
    for k in range(n):
        s = 0.5 - 0.5 * math.cos(math.pi * k / (n - 1))
        path.append(forward_kinematics(skel, Pose((1 - s) * a + s * b))[chain.effectors[0]])
    state: dict[str, Any] = {}
    iters: dict[str, list[int]] = {}

    def ours(i: int) -> None:
        pose = Pose(a) if i == 0 else state["ours"]
        r = solve_ik(skel, pose, {eff: path[i]}, start=start)
        state["ours"] = r.pose
        iters.setdefault("ik-viewer solve_ik", []).append(r.iterations)

    def peer_drag(name: str, peer: Any) -> Callable[[int], None]:
        last = len(chain.slots) - 1

        def run(i: int) -> None:
            q0 = a[peer.q_of] if i == 0 else state[name]
            q, its, _ = dls_solve(
                lambda q: peer.point_jacobian(q, last), q0, path[i], peer.lower, peer.upper, epsilon=DEFAULTS.epsilon
            )
            state[name] = q
            iters.setdefault(name, []).append(its)

        return run

    fns: dict[str, Callable[[int], None]] = {"ik-viewer solve_ik": ours}
    for name, peer in peers.items():
        fns[f"{name} damped loop"] = peer_drag(f"{name} damped loop", peer)
    t = interleaved(fns, n, rounds)
    extra = {k: f"mean iterations {np.mean(v):.2f}" for k, v in iters.items()}
    report(f"drag: a {n}-step target path solved warm, per step", t, "ik-viewer solve_ik", extra)


def bench_long(peers_of: Callable[[list[Body]], dict[str, Any]], rounds: int) -> None:
    n_dofs, iterations = 300, 20
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "chain.asf"
        path.write_text(synthetic_asf(n_dofs))
        skel = load_asf(path)
    last = skel.bones[-1].name
    chain = build_chain(skel, [last], "b1")
    rng = np.random.default_rng(1)
    bodies = tree_of(chain, skel.rest_pose().values)
    peers = peers_of(bodies)
    check_chain(chain, peers, rng, f"{n_dofs}-DOF chain")
    start = random_chain_pose(skel, chain, rng)
    target = forward_kinematics(skel, random_chain_pose(skel, chain, rng))[-1]
    cfg = IKSettings(step=0.1, epsilon=1e-12, max_iterations=iterations, stall_tolerance=0.0, restarts=0)

    def ours(_: int) -> None:
        r = solve_ik(skel, start, {last: target}, start="b1", settings=cfg)
        assert r.iterations == iterations, r

    def peer_run(peer: Any) -> Callable[[int], None]:
        q0 = start.values[peer.q_of]
        b = len(chain.slots) - 1

        def run(_: int) -> None:
            _, its, _ = dls_solve(
                lambda q: peer.point_jacobian(q, b),
                q0,
                target,
                peer.lower,
                peer.upper,
                max_iterations=iterations,
                step=0.1,
                epsilon=1e-12,
            )
            assert its == iterations

        return run

    fns: dict[str, Callable[[int], None]] = {"ik-viewer solve_ik": ours}
    for name, peer in peers.items():
        fns[f"{name} damped loop"] = peer_run(peer)
    t = interleaved(fns, 5, rounds)
    for tt in t.values():
        tt.rounds = [[x / iterations for x in r] for r in tt.rounds]
    report(f"{n_dofs}-DOF serial chain: one iteration ({iterations} a solve, step 0.1)", t, "ik-viewer solve_ik")
    if "Pinocchio damped loop" in t:
        r = t["ik-viewer solve_ik"].median / t["Pinocchio damped loop"].median
        done("one 300-DOF iteration <= 2x Pinocchio's", r <= 2.0, f"{r:.2f}x")


# --------------------------------------------------------------------------- main


def machine() -> str:
    cpu = platform.processor() or "?"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{os.cpu_count()} CPUs ({cpu}), python {sys.version.split()[0]}, numpy {np.__version__}"


def load_peers(bodies: list[Body]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    try:
        out["Pinocchio"] = PinModel(bodies)
    except ImportError:
        pass
    try:
        out["MuJoCo"] = MjModel(bodies)
    except ImportError:
        pass
    return out


def versions() -> str:
    from importlib.metadata import PackageNotFoundError, version

    found = []
    for dist, label in (("pin", "Pinocchio"), ("mujoco", "MuJoCo"), ("mink", "mink")):
        try:
            found.append(f"{label} {version(dist)}")
        except PackageNotFoundError:
            found.append(f"{label} not installed")
    return ", ".join(found)


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5, help="interleaved rounds (default 5)")
    ap.add_argument("--n-reach", type=int, default=1000, help="reach targets (default 1000)")
    ap.add_argument("--n-mink", type=int, default=200, help="of those, solved by mink (default 200)")
    ap.add_argument("--frames", type=int, default=3000, help="whole-clip frames (the clip tiled, default 3000)")
    ap.add_argument("--quick", action="store_true", help="small sizes, for a smoke run")
    ap.add_argument("--only", action="append", choices=("fk", "jacobian", "reach", "drag", "long"))
    args = ap.parse_args(argv)
    if args.quick:
        args.rounds, args.n_reach, args.n_mink, args.frames = 2, 100, 20, 300
    asf = samples_dir() / "cmu_07" / "07-walk.asf"
    amc = samples_dir() / "cmu_07" / "07_05-walk.amc"
    skel = load_asf(asf if asf.exists() else default_skeleton_path())
    if amc.exists() and asf.exists():
        v = load_amc(amc, skel).values
    else:
        v = skel.rest_pose().values[None] + np.random.default_rng(0).normal(0, 0.3, (120, skel.n_dofs))
    tiles = -(-args.frames // len(v))
    clip = np.concatenate([v if k % 2 == 0 else v[::-1] for k in range(tiles)])[: args.frames]
    print(f"bench_peers {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}: {machine()}")
    print(f"peers: {versions()}")
    print(f"skeleton: {asf if asf.exists() else default_skeleton_path()} ({len(skel.bones)} bones, {skel.n_dofs} DOFs)")
    rng = np.random.default_rng(2024)
    only = set(args.only or ("fk", "jacobian", "reach", "drag", "long"))

    print("\nchecks before timing (the models built from the skeleton, against the project's FK and Jacobian):")
    whole = tree_of(whole_chain(skel), skel.rest_pose().values)
    whole_peers = load_peers(whole)
    if not whole_peers:
        print("  no peer installed (pip install -e .[bench]): nothing to compare")
        return 0
    check_whole(skel, whole, whole_peers, rng)
    chain = build_chain(
        skel,
        ["rfingers"] if skel.find("rfingers") is not None else [skel.bones[-1].name],
        "lowerback" if skel.find("lowerback") is not None else None,
    )
    chain_peers = load_peers(tree_of(chain, skel.rest_pose().values))
    check_chain(
        chain,
        chain_peers,
        rng,
        f"chain {skel.bones[chain.start].name} -> {skel.bones[chain.effectors[0]].name} ({chain.n_columns} DOFs)",
    )
    mink = None
    if "MuJoCo" in chain_peers:
        try:
            mink = MinkSolver(chain_peers["MuJoCo"], skel.bones[chain.effectors[0]].name)
        except ImportError:
            pass

    if "fk" in only:
        bench_fk(skel, clip, whole_peers, args.rounds, rng)
    if "jacobian" in only:
        bench_jacobian(chain, chain_peers, args.rounds, rng)
    if "reach" in only:
        bench_reach(chain, chain_peers, mink, args.n_reach, args.n_mink, args.rounds, rng)
    if "drag" in only:
        bench_drag(chain, chain_peers, args.rounds, rng)
    if "long" in only:
        bench_long(load_peers, args.rounds)
    if DONE:
        print("\nissue #30, measured in this run:")
        for what, verdict in DONE:
            print(f"  {what}: {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
