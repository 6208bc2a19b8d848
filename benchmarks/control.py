"""Control step benchmark: pbd's QP IK vs the paper's pseudoinverse vs pink, one process.

Problem (the same for every method): the shipped Panda, its joint limits, the
posture target ``home``, 1 kHz. The TCP target runs a 0.15 m circle with a
+-0.6 rad wrist twist around a point in front of the robot, and for 2 s of
every 6 s jumps 0.9 m away (out of reach: saturation, joint limits and the
elbow singularity get exercised). Each method runs the closed loop (its joint
velocities are integrated) for ``--steps`` steps, round-robin in blocks of
500 steps so they share the machine's load; only the step is timed (checks
run afterwards on the recorded states):

- ``pbd``: :class:`pbd.control.PoseController` (kinematics + dual-gain PID +
  QP IK with nullspace posture), DAQP called directly;
- ``pbd_always_qp``: the same with the solver called on every step;
- ``pseudoinverse``: the same PID with the paper's Eq. 2 (no limits);
- ``pink`` / ``pink_osqp``: pin-pink ``FrameTask`` + ``PostureTask`` (cost
  1e-3) with its default configuration + velocity limits, on its fastest
  solver here and on OSQP; the frame task gain is ``kp dt`` with the PID's
  fast ``kp`` so both aim at the same correction per step.

``twist_residual`` is the median over steps of ``|J qdot - v*| / |v*|`` where
``v*`` is the twist the method asked its IK for (pink: its frame task's
``-gain e / dt``). Prints one JSON object; ``--json`` is accepted for the
house convention. Results also go to ``benchmarks/results/control.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from pbd.control import DifferentialIK, PoseController, PseudoinverseIK, RobotModel
from pbd.control.pid import FAST_GAINS
from pbd.control.realtime import no_collector_pauses
from pbd.control.warmup import warm_up
from pbd.geometry import axis_angle, transform

DT = 1e-3
BLOCK = 500
RESULTS = Path(__file__).resolve().parent / "results" / "control.json"


def target_at(k: int, base: np.ndarray) -> np.ndarray:
    """The moving target of step ``k`` (base frame)."""
    t = k * DT
    if t % 6.0 > 4.0:  # out of reach for 2 s of every 6 s
        return transform(base[:3, :3], base[:3, 3] + np.array([0.9, 0.3, 0.2]))
    a = 2 * math.pi * t / 4.0
    offset = np.array([0.0, 0.15 * math.sin(a), 0.15 * math.cos(a) - 0.15])
    rot = axis_angle([0, 0, 1], 0.6 * math.sin(a)) @ base[:3, :3]
    return transform(rot, base[:3, 3] + offset)


def _stats(times_ns: list[int], cpu_ns: list[int]) -> dict[str, float]:
    """Wall-clock figures (the bars) plus the CPU-time median (immune to preemption)."""
    t = np.asarray(times_ns, dtype=float) / 1e3
    return {
        "median_us": round(float(np.median(t)), 2),
        "p99_us": round(float(np.percentile(t, 99)), 2),
        "max_us": round(float(t.max()), 2),
        "cpu_median_us": round(float(np.median(cpu_ns)) / 1e3, 2),
    }


def _rel(a: np.ndarray, b: np.ndarray) -> float:
    nb = float(np.linalg.norm(b))
    return float(np.linalg.norm(a - b)) / nb if nb > 1e-9 else 0.0


class PbdRunner:
    """Our step, closed loop. Only the step is timed; checks run afterwards."""

    def __init__(self, model: RobotModel, *, always_qp: bool = False) -> None:
        self.model = model
        self.ctrl = PoseController(model, ik=DifferentialIK(model, always_solve=always_qp))
        self.q = model.home.copy()
        self.ctrl.reset(self.q)
        self.times: list[int] = []
        self.cpu: list[int] = []
        self.log: list[tuple[Any, ...]] = []

    def step(self, k: int, target: np.ndarray) -> None:
        q = self.q
        c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
        qdot = self.ctrl.step(q, target, DT, self.model.home)
        self.times.append(time.perf_counter_ns() - t0)
        self.cpu.append(time.thread_time_ns() - c0)
        self.log.append((q, qdot, self.ctrl.last_twist, self.ctrl.last))
        self.q = q + qdot * DT

    def report(self) -> dict[str, Any]:
        model = self.model
        probe = DifferentialIK(model)  # same settings, for the no-posture comparison
        residuals = []
        leak = 0.0
        violations = solved = scaled = damped = 0
        for k, (q, qdot, twist, sol) in enumerate(self.log):
            jac = model.jacobian(q)
            residuals.append(_rel(jac @ qdot, twist))
            solved += sol.solved
            scaled += sol.scale < 1.0 - 1e-9
            damped += sol.damped
            if not sol.solved and not sol.damped and k % 5 == 0:
                # Posture leak: the task-space effect of adding the posture objective.
                plain = probe.solve(q, twist, None, DT, jac)
                if not plain.solved:
                    leak = max(leak, _rel(jac @ qdot, jac @ plain.qdot))
            violations += int(np.any(np.abs(qdot) > model.v_max))
            violations += int(not model.within_limits(q + qdot * DT))
        n = len(self.times)
        out = _stats(self.times, self.cpu)
        out.update(
            twist_residual=float(np.median(residuals)),
            posture_leak=leak,
            limit_violations=violations,
            solver_fraction=round(solved / n, 4),
            scaled_fraction=round(scaled / n, 4),
            damped_fraction=round(damped / n, 4),
            steps=n,
        )
        return out


class PseudoinverseRunner:
    """The paper's law with the same PID (no limits: violations are counted)."""

    def __init__(self, model: RobotModel) -> None:
        self.model = model
        self.ctrl = PoseController(model, ik=PseudoinverseIK(model))
        self.q = model.home.copy()
        self.ctrl.reset(self.q)
        self.times: list[int] = []
        self.cpu: list[int] = []
        self.log: list[tuple[Any, ...]] = []

    def step(self, k: int, target: np.ndarray) -> None:
        q = self.q
        c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
        qdot = self.ctrl.step(q, target, DT, self.model.home)
        self.times.append(time.perf_counter_ns() - t0)
        self.cpu.append(time.thread_time_ns() - c0)
        self.log.append((q, qdot, self.ctrl.last_twist))
        self.q = q + qdot * DT

    def report(self) -> dict[str, Any]:
        model = self.model
        residuals = []
        violations = 0
        peak = 0.0
        for q, qdot, twist in self.log:
            residuals.append(_rel(model.jacobian(q) @ qdot, twist))
            violations += int(np.any(np.abs(qdot) > model.v_max))
            violations += int(not model.within_limits(q + qdot * DT))
            peak = max(peak, float(np.abs(qdot).max()))
        out = _stats(self.times, self.cpu)
        out.update(
            twist_residual=float(np.median(residuals)),
            limit_violations=violations,
            peak_joint_speed=round(peak, 3),
            steps=len(self.times),
        )
        return out


class PinkRunner:
    """pin-pink FrameTask + PostureTask on the same problem (benchmark-only dependency)."""

    def __init__(self, model: RobotModel, solver: str, **solver_kw: Any) -> None:
        import pink
        import pink.exceptions
        from pink.tasks import FrameTask, PostureTask

        self.pink = pink
        self.model = model
        self.solver, self.solver_kw = solver, solver_kw
        self.gain = FAST_GAINS.kp_linear * DT
        self.frame = FrameTask(
            model.tcp_frame, position_cost=1.0, orientation_cost=1.0, gain=self.gain
        )
        posture = PostureTask(cost=1e-3)
        posture.set_target(model.home.copy())
        self.tasks = [self.frame, posture]
        self.config = pink.Configuration(model.model, model.model.createData(), model.home.copy())
        self.failures = 0
        self.times: list[int] = []
        self.cpu: list[int] = []
        self.log: list[tuple[Any, ...]] = []

    def step(self, k: int, target: np.ndarray) -> None:
        pink, config, frame = self.pink, self.config, self.frame
        q = config.q.copy()
        c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
        config.update()
        frame.set_target(pin.SE3(target[:3, :3], target[:3, 3]))
        try:
            v = pink.solve_ik(
                config, self.tasks, DT, solver=self.solver, safety_break=False, **self.solver_kw
            )
        except pink.exceptions.NoSolutionFound:
            # Infeasible (e.g. after overshooting a limit): pink has no answer; hold.
            v = np.zeros(self.model.nq)
            self.failures += 1
        self.times.append(time.perf_counter_ns() - t0)
        self.cpu.append(time.thread_time_ns() - c0)
        self.log.append((q, v, target))
        config.integrate_inplace(v, DT)

    def report(self) -> dict[str, Any]:
        from pink.tasks import FrameTask

        model = self.model
        frame = FrameTask(model.tcp_frame, position_cost=1.0, orientation_cost=1.0, gain=self.gain)
        scratch = self.pink.Configuration(model.model, model.model.createData(), model.home.copy())
        residuals = []
        violations = 0
        for q, v, target in self.log:
            scratch.update(q)
            frame.set_target(pin.SE3(target[:3, :3], target[:3, 3]))
            wanted = -self.gain * frame.compute_error(scratch)
            residuals.append(_rel(frame.compute_jacobian(scratch) @ (v * DT), wanted))
            violations += int(np.any(np.abs(v) > model.v_max + 1e-9))
            violations += int(not model.within_limits(q + v * DT))
        out = _stats(self.times, self.cpu)
        out.update(
            twist_residual=float(np.median(residuals)),
            limit_violations=violations,
            no_solution_steps=self.failures,
            solver=self.solver,
            steps=len(self.times),
        )
        return out


def qp_backends(model: RobotModel, samples: int = 300) -> dict[str, Any]:
    """Our QP alone, every step through the solver, per backend (choice of the hot path)."""
    rng = np.random.default_rng(0)
    cases = []
    for _ in range(samples):
        q = np.clip(model.home + rng.uniform(-0.8, 0.8, model.nq), model.q_min, model.q_max)
        twist = rng.normal(size=6) * np.r_[0.3, 0.3, 0.3, 1.0, 1.0, 1.0]
        cases.append((q, twist, model.jacobian(q)))
    out: dict[str, Any] = {}
    ref = [
        DifferentialIK(model, always_solve=True).solve(q, t, model.home, DT, j).qdot
        for q, t, j in cases
    ]
    for name in ("daqp", "qpsolvers:daqp", "osqp"):
        ik = DifferentialIK(model, always_solve=True, solver=name)
        times: list[int] = []
        cpu: list[int] = []
        err, agree = 0.0, 0
        for (q, t, j), r in zip(cases, ref, strict=True):
            c0, t0 = time.thread_time_ns(), time.perf_counter_ns()
            sol = ik.solve(q, t, model.home, DT, j)
            times.append(time.perf_counter_ns() - t0)
            cpu.append(time.thread_time_ns() - c0)
            dev = float(np.abs(sol.qdot - r).max())
            err = max(err, dev)
            agree += dev <= 1e-6
        stats = _stats(times, cpu)
        stats["max_deviation_from_daqp"] = err
        stats["agree_1e-6_fraction"] = agree / len(cases)
        out[name] = stats
    return out


def priority_ablation(model: RobotModel, steps: int = 4000) -> dict[str, Any]:
    """Stage 1 only (weighted scale vs posture) vs the lexicographic second stage.

    Scenario: a constant 0.2 m/s twist straight out of reach from ``home``
    with the posture target ``home``, so velocity bounds bind while the arm
    stretches into the elbow singularity. ``flips``: steps where some joint's
    command reverses its change by more than 1e-3 rad/s twice in a row
    (chatter); ``max_change``: largest command change per step (rad/s).
    """
    q0 = model.home.copy()
    out_dir = model.fk(q0)[:3, 3] - model.frame_pose(q0, "panda_link2")[:3, 3]
    out_dir[2] = 0.0
    twist = np.r_[0.2 * out_dir / np.linalg.norm(out_dir), 0.0, 0.0, 0.0]
    result: dict[str, Any] = {}
    for name, second in (("single_stage", False), ("lexicographic", True)):
        ik = DifferentialIK(model, second_stage=second)
        q = q0.copy()
        cmds, times, scales = [], [], []
        for _ in range(steps):
            t0 = time.perf_counter_ns()
            sol = ik.solve(q, twist, q0, DT)
            if sol.solved:
                times.append(time.perf_counter_ns() - t0)
            cmds.append(sol.qdot)
            scales.append(sol.scale)
            q = q + sol.qdot * DT
        change = np.diff(np.array(cmds), axis=0)
        flips = (change[1:] * change[:-1] < 0) & (np.abs(change[1:]) > 1e-3)
        flips &= np.abs(change[:-1]) > 1e-3
        result[name] = {
            "flips": int(flips.any(axis=1).sum()),
            "max_change": round(float(np.abs(change).max()), 4),
            "solver_steps": len(times),
            "solver_median_us": round(float(np.median(times)) / 1e3, 2) if times else None,
            "mean_scale": round(float(np.mean(scales)), 4),
        }
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print JSON (always on)")
    parser.add_argument("--steps", type=int, default=20000, help="steps per method (>= 1e4)")
    args = parser.parse_args()
    if os.environ.get("OPENBLAS_NUM_THREADS") != "1":
        # A 1 kHz loop needs single-threaded BLAS: multi-threaded OpenBLAS on
        # 6x6 LAPACK calls stalls for milliseconds when cores are contended.
        # The variable must be set before numpy loads, hence the re-exec.
        os.environ["OPENBLAS_NUM_THREADS"] = "1"
        os.environ["OMP_NUM_THREADS"] = "1"
        os.execv(sys.executable, [sys.executable, *sys.argv])
    warnings.simplefilter("ignore")
    # OSQP's C code prints to stdout; keep stdout for the one JSON object.
    sys.stdout.flush()
    saved_stdout = os.dup(1)
    os.dup2(2, 1)
    try:
        # no collector pass lands on one method's timed step (the logs of all of them
        # grow for the whole run); all methods run with the same setting
        with no_collector_pauses():
            result = run_all(args.steps)
    finally:
        sys.stdout.flush()
        os.dup2(saved_stdout, 1)
        os.close(saved_stdout)
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(result, indent=2)
    RESULTS.write_text(text + "\n")
    print(text)


def run_all(steps: int) -> dict[str, Any]:
    """Every measurement of the benchmark, in one process."""
    model = RobotModel.builtin("panda")
    result: dict[str, Any] = {
        "problem": "panda, 1 kHz, circle + wrist twist, 2 s of 6 s out of reach, posture = home",
        # the compiled kernels load first, as every arm controller loads them when built
        "kernel_warm_up_s": round(warm_up(), 3),
        "machine": {
            "python": platform.python_version(),
            "processor": platform.machine(),
            "cpus": os.cpu_count(),
            "load_average_1min": round(os.getloadavg()[0], 2),
            "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
        },
    }
    osqp_kw = {
        "eps_abs": 1e-9,
        "eps_rel": 1e-9,
        "polishing": True,
        "max_iter": 50000,
        "adaptive_rho_interval": 25,
    }
    runners = {
        "pbd": PbdRunner(model),
        "pbd_always_qp": PbdRunner(model, always_qp=True),
        "pseudoinverse": PseudoinverseRunner(model),
        "pink_daqp": PinkRunner(model, "daqp"),
        "pink_osqp": PinkRunner(model, "osqp", **osqp_kw),
    }
    base = model.fk(model.home)
    targets = [target_at(k, base) for k in range(steps)]
    # Round-robin in blocks of BLOCK steps: each method runs its own closed loop
    # with warm caches inside a block, and all see the same machine load over
    # the run (the machine is shared).
    for start in range(0, steps, BLOCK):
        for runner in runners.values():
            for k in range(start, min(start + BLOCK, steps)):
                runner.step(k, targets[k])
    reports = {name: r.report() for name, r in runners.items()}
    result["pbd"] = reports["pbd"]
    result["pbd_always_qp"] = reports["pbd_always_qp"]
    result["pseudoinverse"] = reports["pseudoinverse"]
    fastest = min((reports["pink_daqp"], reports["pink_osqp"]), key=lambda r: r["median_us"])
    result["pink"] = fastest
    result["pink_osqp"] = reports["pink_osqp"]
    result["qp_backends"] = qp_backends(model)
    result["priority_ablation"] = priority_ablation(model)
    result["speedup_vs_pink"] = round(fastest["median_us"] / result["pbd"]["median_us"], 2)
    result["speedup_vs_pink_cpu"] = round(
        fastest["cpu_median_us"] / result["pbd"]["cpu_median_us"], 2
    )
    result["speedup_vs_pink_always_qp"] = round(
        fastest["median_us"] / result["pbd_always_qp"]["median_us"], 2
    )
    pbd = result["pbd"]
    result["bars"] = {
        "median_le_40us": pbd["median_us"] <= 40.0,
        "p99_le_150us": pbd["p99_us"] <= 150.0,
        "speedup_ge_2.5": result["speedup_vs_pink"] >= 2.5,
        "zero_limit_violations": pbd["limit_violations"] == 0,
        "posture_leak_le_1e-6": pbd["posture_leak"] <= 1e-6,
    }
    return result


if __name__ == "__main__":
    main()
