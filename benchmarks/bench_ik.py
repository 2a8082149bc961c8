"""IK benchmark: reach, drag, full body and scaling, against ikpy in the same run.

A script, not a test: ``python benchmarks/bench_ik.py [--quick] [--n-reach N]``.
It prints medians (milliseconds) and the ratios to ikpy measured in the same
process, so a loaded machine slows both sides alike. ikpy is optional (the
project's ``bench`` extra); without it the ikpy rows are skipped.

Skeleton: ``cmu_07/07-walk.asf`` from the samples folder (``IK_VIEWER_SAMPLES``
or ``../shared/asf_amc`` next to the repository), else the bundled humanoid.
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ik_viewer import IKSettings, Pose, Skeleton, build_chain, forward_kinematics, load_asf, solve_ik
from ik_viewer.ik.chain import NUMPY_MIN_COLUMNS, Chain
from ik_viewer.resources import default_skeleton_path, samples_dir

REPO = Path(__file__).resolve().parents[1]

# (part, quantity, measured, target, "<=" or ">=", unit), filled by the parts and
# printed against the targets of issue #3 at the end.
RESULTS: list[tuple[str, str, float, float, str, str]] = []


def check(part: str, quantity: str, value: float, target: float, sense: str, unit: str) -> str:
    """Record a measured value against its target; returns ``met`` or ``MISSED``."""
    ok = value <= target if sense == "<=" else value >= target
    RESULTS.append((part, quantity, value, target, sense, unit))
    return "met" if ok else "MISSED"


def print_summary() -> None:
    """The issue's targets, each with the value measured in this run."""
    if not RESULTS:
        return
    print("\ntargets (issue #3), measured in this run:")
    print(f"  {'part':<12s} {'quantity':<42s} {'measured':>12s} {'target':>12s}")
    for part, quantity, value, target, sense, unit in RESULTS:
        ok = value <= target if sense == "<=" else value >= target
        print(
            f"  {part:<12s} {quantity:<42s} {value:>10.3f}{unit:<2s} {sense} {target:>7.3g}{unit:<2s} "
            f"{'met' if ok else 'MISSED'}"
        )


def load_skeleton() -> tuple[Skeleton, str]:
    path = samples_dir() / "cmu_07" / "07-walk.asf"
    if not path.exists():
        path = default_skeleton_path()
    return load_asf(path), str(path)


def ms(seconds: Sequence[float]) -> float:
    return statistics.median(seconds) * 1e3


def random_chain_pose(skel: Skeleton, chain: Chain, rng: np.random.Generator, base: Pose | None = None) -> Pose:
    """A pose with the chain's DOFs uniform within their limits (±π where unlimited)."""
    v = (base or skel.rest_pose()).values.copy()
    lo = np.maximum(skel.lower_limits()[chain.dofs], -math.pi)
    hi = np.minimum(skel.upper_limits()[chain.dofs], math.pi)
    v[chain.dofs] = rng.uniform(lo, hi)
    return Pose(v)


# --------------------------------------------------------------------------- ikpy


def rpy_of(R: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw with ``R = Rz(yaw) Ry(pitch) Rx(roll)`` (ikpy's ``rpy_matrix``)."""
    pitch = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    roll = math.atan2(R[2, 1], R[2, 2])
    yaw = math.atan2(R[1, 0], R[0, 0])
    return roll, pitch, yaw


def ikpy_chain(chain: Chain, rest_values: np.ndarray):  # type: ignore[no-untyped-def]
    """The same serial chain as an ikpy Chain: one revolute link per rotation token.

    Link ``i`` is translation, then fixed orientation, then its joint rotation,
    as in ikpy. A bone's first token carries ``K_b`` and the parent's end
    offset; a final fixed link carries the effector's end offset.
    """
    from ikpy.chain import Chain as IkpyChain
    from ikpy.link import OriginLink, URDFLink

    base = chain.base_frame(rest_values.tolist())
    F = np.array(base[:9]).reshape(3, 3)
    links = [
        OriginLink(),
        URDFLink("base", np.array(base[9:]), np.array(rpy_of(F)), joint_type="fixed"),
    ]
    skel = chain.skeleton
    lower, upper = skel.lower_limits(), skel.upper_limits()
    offset = np.zeros(3)
    for slot in chain.slots:
        K = np.array(slot.K).reshape(3, 3)
        toks = list(zip(reversed(slot.rot_dofs), reversed(slot.rot_axes), strict=True))
        if not toks:
            links.append(URDFLink(f"b{slot.bone}", offset, np.array(rpy_of(K)), joint_type="fixed"))
        for k, (dof, axis) in enumerate(toks):
            e = np.zeros(3)
            e[axis] = 1.0
            lo, hi = lower[dof], upper[dof]
            links.append(
                URDFLink(
                    f"d{dof}",
                    offset if k == 0 else np.zeros(3),
                    np.array(rpy_of(K)) if k == 0 else np.zeros(3),
                    rotation=e,
                    bounds=(lo if np.isfinite(lo) else None, hi if np.isfinite(hi) else None),
                )
            )
        offset = np.array(slot.v_axis) * slot.length
    links.append(URDFLink("effector", offset, np.zeros(3), joint_type="fixed"))
    mask = [link.joint_type == "revolute" for link in links]
    order = [int(link.name[1:]) for link in links if link.joint_type == "revolute"]
    return IkpyChain(links, active_links_mask=mask, jax_precompile=False), order


def ikpy_joints(ikc, order: list[int], values: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    out = np.zeros(len(ikc.links))
    out[np.array(ikc.active_links_mask)] = values[order]
    return out


# --------------------------------------------------------------------------- parts


def bench_reach(skel: Skeleton, n: int, n_ikpy: int, rng: np.random.Generator) -> dict[str, float]:
    print("\n(a) reach: lowerback -> rfingers from the rest pose, tolerance 1e-3 file units")
    chain = build_chain(skel, ["rfingers"], "lowerback")
    eff = skel.index("rfingers")
    targets = [forward_kinematics(skel, random_chain_pose(skel, chain, rng))[eff] for _ in range(n)]
    rest = skel.rest_pose()
    times, ok, first_stalled, recovered, iters = [], 0, 0, 0, []
    flexible = IKSettings(spine_stiffness=1.0)
    times_1, iters_1 = [], []
    for t in targets:
        t0 = time.perf_counter()
        r = solve_ik(skel, rest, {"rfingers": t}, start="lowerback", epsilon=1e-3)
        times.append(time.perf_counter() - t0)
        ok += r.converged
        iters.append(r.iterations)
        if r.restarts:
            first_stalled += 1
            recovered += r.converged
        # The same solve with a spine as flexible as the arm, interleaved: the stiffness's cost.
        t0 = time.perf_counter()
        r1 = solve_ik(skel, rest, {"rfingers": t}, start="lowerback", epsilon=1e-3, settings=flexible)
        times_1.append(time.perf_counter() - t0)
        iters_1.append(r1.iterations)
    ours = ms(times)
    print(
        f"  ik-viewer dls: {n} targets, {len(chain.dofs)} DOFs: success {100 * ok / n:.1f} %, "
        f"median {ours:.3f} ms, p90 {np.percentile(times, 90) * 1e3:.3f} ms, "
        f"median iterations {statistics.median(iters):g}"
    )
    print(f"  stalled on the first attempt: {first_stalled}, recovered by re-seeding: {recovered}")
    flex = ms(times_1)
    stiff_ratio = ours / flex
    verdict = check("(a) reach", "stiff spine / spine_stiffness=1 (median)", stiff_ratio, 1.15, "<=", "x")
    print(
        f"  default spine_stiffness={IKSettings().spine_stiffness:g}: median {ours:.3f} ms, "
        f"mean {np.mean(iters):.2f} iterations; spine_stiffness=1: median {flex:.3f} ms, "
        f"mean {np.mean(iters_1):.2f} iterations; ratio {stiff_ratio:.3f}x "
        f"(target <= 1.15x: {verdict})"
    )
    print(
        f"  target: success >= 99.5 % {check('(a) reach', 'success', 100 * ok / n, 99.5, '>=', '%')}, "
        f"median <= 0.3 ms {check('(a) reach', 'median per solve', ours, 0.3, '<=', 'ms')}"
    )
    out = {"reach_success": 100 * ok / n, "reach_ms": ours}
    try:
        import ikpy  # noqa: F401
    except ImportError:
        print("  ikpy not installed: no comparison")
        return out
    ikc, order = ikpy_chain(chain, rest.values)
    # The two chains must be the same: compare FK at random poses.
    dev = 0.0
    for _ in range(20):
        pose = random_chain_pose(skel, chain, rng)
        ours_p = forward_kinematics(skel, pose)[eff]
        theirs = ikc.forward_kinematics(ikpy_joints(ikc, order, pose.values))[:3, 3]
        dev = max(dev, float(np.abs(ours_p - theirs).max()))
    print(f"  ikpy chain: {sum(ikc.active_links_mask)} joints, FK deviation from ours {dev:.2e}")
    init = ikpy_joints(ikc, order, rest.values)
    times_i, ok_i = [], 0
    for t in targets[:n_ikpy]:
        t0 = time.perf_counter()
        q = ikc.inverse_kinematics(target_position=t, initial_position=init)
        times_i.append(time.perf_counter() - t0)
        ok_i += float(np.linalg.norm(ikc.forward_kinematics(q)[:3, 3] - t)) < 1e-3
    theirs = ms(times_i)
    print(
        f"  ikpy {ikpy_version()}: first {n_ikpy} of the same targets: success "
        f"{100 * ok_i / n_ikpy:.1f} %, median {theirs:.3f} ms"
    )
    verdict = check("(a) reach", "ikpy / ik-viewer (median per solve)", theirs / ours, 50.0, ">=", "x")
    print(f"  ratio ikpy / ik-viewer (median per solve): {theirs / ours:.0f}x (target >= 50x: {verdict})")
    out["ikpy_ms"] = theirs
    out["ratio"] = theirs / ours
    return out


def ikpy_version() -> str:
    import ikpy

    return str(getattr(ikpy, "__version__", "?"))


def bench_recovery(skel: Skeleton, n: int, rng: np.random.Generator) -> None:
    print("\n    stall recovery: rclavicle -> rfingers (tight limits), rest pose, reachable targets")
    chain = build_chain(skel, ["rfingers"], "rclavicle")
    eff = skel.index("rfingers")
    rest = skel.rest_pose()
    targets = [forward_kinematics(skel, random_chain_pose(skel, chain, rng))[eff] for _ in range(n)]
    for label, base in (
        ("default settings (mid-range pull on)", IKSettings()),
        ("mid-range pull off (limit_bias=0)", IKSettings(limit_bias=0.0)),
    ):
        stalled = recovered = 0
        for t in targets:
            r0 = solve_ik(skel, rest, {"rfingers": t}, start="rclavicle", settings=base, restarts=0)
            if r0.converged:
                continue
            stalled += 1
            r = solve_ik(skel, rest, {"rfingers": t}, start="rclavicle", settings=base, restarts=10, max_iterations=300)
            recovered += r.converged
        rate = f"{100 * recovered / stalled:.1f} %" if stalled else "n/a"
        print(
            f"  {label}: {stalled}/{n} stalled without re-seeding; "
            f"re-seeding (up to 10) recovered {recovered}: recovery rate {rate}"
        )


def bench_drag(skel: Skeleton, n_frames: int, rng: np.random.Generator) -> None:
    print(f"\n(b) drag: lowerback -> rfingers, a {n_frames}-step target path, solved warm")
    chain = build_chain(skel, ["rfingers"], "lowerback")
    eff = skel.index("rfingers")
    a = random_chain_pose(skel, chain, rng).values
    b = random_chain_pose(skel, chain, rng).values
    path = []
    for k in range(n_frames):  # a smooth path of reachable points, ~0.1-0.3 units apart
        s = 0.5 - 0.5 * math.cos(math.pi * k / (n_frames - 1))
        path.append(forward_kinematics(skel, Pose((1 - s) * a + s * b))[eff])
    steps = np.linalg.norm(np.diff(np.array(path), axis=0), axis=1)
    pose = Pose(a)
    settings = IKSettings()
    times, ok, iters = [], 0, []
    for t in path:
        t0 = time.perf_counter()
        r = solve_ik(skel, pose, {"rfingers": t}, start="lowerback", settings=settings)
        times.append(time.perf_counter() - t0)
        pose = r.pose
        ok += r.converged
        iters.append(r.iterations)
    print(
        f"  ik-viewer: median {ms(times):.3f} ms per frame, p90 {np.percentile(times, 90) * 1e3:.3f} ms, "
        f"converged {ok}/{n_frames}, mean {np.mean(iters):.2f} iterations, "
        f"target moves {np.median(steps):.3f} units per frame (median)"
    )
    print(f"  target: median <= 0.1 ms per frame {check('(b) drag', 'median per frame', ms(times), 0.1, '<=', 'ms')}")
    try:
        ikc, order = ikpy_chain(chain, skel.rest_pose().values)
    except ImportError:
        return
    q = ikpy_joints(ikc, order, a)
    times_i = []
    for t in path[: min(60, n_frames)]:
        t0 = time.perf_counter()
        q = ikc.inverse_kinematics(target_position=t, initial_position=q)
        times_i.append(time.perf_counter() - t0)
    print(
        f"  ikpy (first {len(times_i)} frames, warm): median {ms(times_i):.3f} ms per frame, "
        f"ratio {ms(times_i) / ms(times):.0f}x"
    )


def bench_full_body(skel: Skeleton, n: int, rng: np.random.Generator) -> None:
    names = [x for x in ("lhand", "rhand", "lfoot", "rfoot", "head") if x in {b.name for b in skel.bones}]
    print(f"\n(c) full body: {len(names)} effectors ({', '.join(names)}) from the root, rest pose")
    chain = build_chain(skel, names, None)
    idx = [skel.index(x) for x in names]
    rest = skel.rest_pose()
    root_rot = [skel.dof_index("root", t) for t in ("rx", "ry", "rz") if t in skel.bones[0].dofs]
    for label, spread in (("root rotation within ±0.5 rad", 0.5), ("root rotation uniform ±π", math.pi)):
        times, ok, iters = [], 0, []
        for _ in range(n):
            v = random_chain_pose(skel, chain, rng).values.copy()
            v[root_rot] = rng.uniform(-spread, spread, len(root_rot))
            p = forward_kinematics(skel, Pose(v))
            targets = {x: p[i] for x, i in zip(names, idx, strict=True)}
            t0 = time.perf_counter()
            r = solve_ik(skel, rest, targets)
            times.append(time.perf_counter() - t0)
            ok += r.converged
            iters.append(r.iterations)
        print(
            f"  targets from random in-limit poses, {label}: {len(chain.dofs)} DOFs, {3 * len(names)} rows: "
            f"success {100 * ok / n:.1f} %, median {ms(times):.3f} ms, p90 {np.percentile(times, 90) * 1e3:.3f} ms, "
            f"median iterations {statistics.median(iters):g}"
        )
        print(f"    target: median <= 1 ms {check('(c) body', f'median, {label}', ms(times), 1.0, '<=', 'ms')}")
    print("  (ikpy solves one effector per chain, so it has no counterpart here)")


def synthetic_asf(n_dofs: int) -> str:
    """A serial chain of bones with ``n_dofs`` rotation DOFs in all, token orders mixed."""
    orders = ("rx ry rz", "rz rx ry", "ry rz rx", "rx rz", "ry")
    lines = [
        ":version 1.10",
        ":name synthetic",
        ":units",
        "  length 1",
        "  angle deg",
        ":root",
        "  order TX TY TZ RX RY RZ",
        "  axis XYZ",
        "  position 0 0 0",
        "  orientation 0 0 0",
        ":bonedata",
    ]
    rng = np.random.default_rng(n_dofs)
    left, i = n_dofs, 0
    while left > 0:
        i += 1
        dofs = orders[(i - 1) % len(orders)].split()[: min(3, left)]
        left -= len(dofs)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        ax = rng.uniform(-30, 30, 3)
        lines += [
            "  begin",
            f"    name b{i}",
            f"    direction {d[0]:.6f} {d[1]:.6f} {d[2]:.6f}",
            f"    length {1.0 / math.sqrt(n_dofs / 3):.6f}",
            f"    axis {ax[0]:.3f} {ax[1]:.3f} {ax[2]:.3f} XYZ",
            f"    dof {' '.join(dofs)}",
            "    limits " + "\n      ".join("(-180 180)" for _ in dofs),
            "  end",
        ]
    lines += [":hierarchy", "  begin", "    root b1"]
    lines += [f"    b{k} b{k + 1}" for k in range(1, i)]
    lines += ["  end", ""]
    return "\n".join(lines)


def per_iteration_s(skel: Skeleton, backend: str | None) -> float:
    """Seconds per iteration of one 20-iteration solve (step 0.1: no early exit)."""
    last = skel.bones[-1].name
    chain = build_chain(skel, [last], "b1")
    rng = np.random.default_rng(1)
    start = random_chain_pose(skel, chain, rng)
    target = forward_kinematics(skel, random_chain_pose(skel, chain, rng))[-1]
    cfg = IKSettings(step=0.1, epsilon=1e-12, max_iterations=20, stall_tolerance=0.0, restarts=0)
    t0 = time.perf_counter()
    r = solve_ik(skel, start, {last: target}, start="b1", settings=cfg, backend=backend)
    elapsed = time.perf_counter() - t0
    assert r.iterations == 20, r
    return elapsed / r.iterations


def slope(xs: Sequence[float], ys: Sequence[float]) -> float:
    return float(np.polyfit(np.log(xs), np.log(ys), 1)[0])


def bench_scaling(sizes: Sequence[int], repeats: int) -> None:
    print(
        "\n(d) scaling: synthetic serial chains, one effector, dls, time per iteration "
        f"(20 iterations per solve, median of {repeats} solves, backends interleaved)"
    )
    backends = {"auto": None, "python": "python", "numpy": "numpy"}
    rows: dict[str, list[float]] = {b: [] for b in backends}
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            path = Path(tmp) / f"chain{n}.asf"
            path.write_text(synthetic_asf(n))
            skel = load_asf(path)
            samples: dict[str, list[float]] = {b: [] for b in backends}
            for be in backends.values():
                per_iteration_s(skel, be)  # warm-up: compile and cache the chain
            for _ in range(repeats):
                for b, be in backends.items():
                    samples[b].append(per_iteration_s(skel, be))
            for b in backends:
                rows[b].append(ms(samples[b]))
    print("  DOFs      " + "".join(f"{n:>9d}" for n in sizes))
    for b, ys in rows.items():
        print(f"  {b:<8s}  " + "".join(f"{y:9.4f}" for y in ys) + "  ms/iteration")
    for b, ys in rows.items():
        s = slope(sizes, ys)
        verdict = ""
        if b == "auto":
            verdict = f"  target <= 1.1: {check('(d) scaling', 'log-log slope (auto)', s, 1.1, '<=', '')}"
        print(f"  log-log slope {b:<6s} {s:.2f}  (10 to {sizes[-1]} DOFs){verdict}")
    if 300 in sizes:
        k = sizes.index(300)
        verdict = check("(d) scaling", "per iteration at 300 DOFs (auto)", rows["auto"][k], 0.25, "<=", "ms")
        print(
            f"  at 300 DOFs: {rows['auto'][k]:.4f} ms per iteration (auto = numpy above {NUMPY_MIN_COLUMNS} DOFs), "
            f"target <= 0.25 ms: {verdict}"
        )


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-reach", type=int, default=1000, help="reach targets (default 1000)")
    ap.add_argument("--n-ikpy", type=int, default=200, help="of those, solved by ikpy too (default 200)")
    ap.add_argument("--quick", action="store_true", help="small sample sizes, for a smoke run")
    ap.add_argument("--only", choices=("reach", "drag", "body", "scaling"), action="append")
    args = ap.parse_args(argv)
    if args.quick:
        args.n_reach, args.n_ikpy = 100, 10
    skel, path = load_skeleton()
    print(
        f"skeleton: {path}  (python {sys.version.split()[0]}, numpy {np.__version__}, "
        f"{os.cpu_count()} CPUs; medians, so a shared machine is noisy)"
    )
    rng = np.random.default_rng(2024)
    gc.collect()
    run: dict[str, Callable[[], object]] = {
        "reach": lambda: (
            bench_reach(skel, args.n_reach, min(args.n_ikpy, args.n_reach), rng),
            bench_recovery(skel, 100 if args.quick else 500, rng),
        ),
        "drag": lambda: bench_drag(skel, 300, rng),
        "body": lambda: bench_full_body(skel, 50 if args.quick else 300, rng),
        "scaling": lambda: bench_scaling(
            [10, 30, 100, 300, 1000] if args.quick else [10, 20, 50, 100, 200, 300, 500, 1000],
            5 if args.quick else 15,
        ),
    }
    for name in args.only or list(run):
        run[name]()
    print_summary()
    return 0


if __name__ == "__main__":
    sys.exit(main())
