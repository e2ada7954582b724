"""Benchmark of the FEM truth plant: stepping cost, real-time factor, accuracy.

Run ``python benchmarks/bench_fem_plant.py``. It prints its figures; it is not a test.

Main figures (issue 24): 5 s of the paper's 40 V motor step (Fig. 4) and 5 s of the
paper's MPC loop on the FEM (the 57 degree move, default tuning; only the plant's ``step``
calls are timed), for "today's default" (the plant before issue 24, built with its
settings spelled out, :data:`LEGACY`, on Exudyn's regular module) and then each change of
issue 24 added in turn, ending with the shipped defaults on Exudyn's fast module. Each
Exudyn module runs in its own worker process (one module per process, see
:mod:`fem_plant.exudyn_module`); the workers take turns, one run at a time, best of
``--repeats``, so every ratio is measured in the same run. Targets: the 40 V step at least
25 x real time and at most 0.6 of today's default's time; the MPC loop at least 22 x real
time and at most 0.9 of today's time.

Then the accuracy contract: max error / max |reference| of theta, tip deflection and v_oc,
for the 40 V step and for the MPC's own command sequence (recorded in the loop on the
shipped plant) replayed open loop, against a fine converged reference (32 elements,
h = 1.25e-4 s, the first step_size after every jump in 16 pieces, full Newton at 1e-8, full
Gauss integration). Contract: tip and v_oc within 0.12 %, theta within 0.01 %.

Options: ``--study`` (the post-jump split and step-size study behind the defaults, the
reduced integration's model change, the Jacobian rule's threshold, then the older step-size
and Newton-tolerance studies), ``--meshes`` (8, 16, 32 elements: stepping vs one
uninterrupted solve), ``--long-beam`` (an 8 m beam at 32 elements), ``--imperfections``
and ``--imperfections-only`` (real-time factors with the rig's imperfections I3-I6 on,
target 8 x); see docs/fem_plant.md.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing as mp
import os
import time
from typing import Any

import numpy as np

from fem_plant.plant import (
    ACCURACY_CONTRACT,
    CONVERGED_REFERENCE_SETTINGS,
    LEGACY_SOLVER_SETTINGS,
    FemPlant,
)
from fem_plant.rig import (
    STANDARD_GRAVITY,
    TYPICAL_AMPLIFIER_DYNAMICS,
    TYPICAL_HUB_FRICTION,
    RigSpec,
)
from reduced_model.modes import clamped_free_roots

DT = 0.01  # s, sample time (G5)
DURATION = 5.0  # s
V_M = 40.0  # V, the paper's open-loop motor step (Fig. 4)
OUTPUTS = ("theta", "tip_deflection", "v_oc")


def _stepped(plant: FemPlant, inputs: np.ndarray) -> tuple[float, np.ndarray]:
    """Reset, step through ``inputs`` (shape (N, 2)) at DT; wall time (s) and outputs (N, 3)."""
    plant.reset()
    out = np.empty((len(inputs), len(OUTPUTS)))
    t0 = time.perf_counter()
    for k, u in enumerate(inputs):
        plant.step(u, DT)
        out[k] = [plant.signals[name] for name in OUTPUTS]
    return time.perf_counter() - t0, out


def _uninterrupted(plant: FemPlant, u: np.ndarray, duration: float) -> float:
    plant.reset()
    t0 = time.perf_counter()
    plant.step(u, duration)
    return time.perf_counter() - t0


def _errors(out: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """Max abs error of each output relative to the reference's max magnitude, shape (3,)."""
    return np.max(np.abs(out - ref), axis=0) / np.max(np.abs(ref), axis=0)


def main_figures(rig: RigSpec, repeats: int) -> None:
    n_steps = round(DURATION / DT)
    inputs = np.tile([V_M, 0.0], (n_steps, 1))
    print(f"5 s of the {V_M:g} V motor step, dt = {DT} s; best of {repeats} runs")
    print(
        f"{'elements':>8} {'h (s)':>7} {'stepping (s)':>12} {'RT factor':>9} "
        f"{'us/step':>8} {'one solve (s)':>13} {'ratio':>6}"
    )
    for n in (8, 16, 32):
        plant = FemPlant(rig, n_elements=n)
        t_step = min(_stepped(plant, inputs)[0] for _ in range(repeats))
        t_one = min(_uninterrupted(plant, np.array([V_M, 0.0]), DURATION) for _ in range(repeats))
        print(
            f"{n:>8} {plant.step_size:>7.1e} {t_step:>12.3f} {DURATION / t_step:>9.1f} "
            f"{1e6 * t_step / n_steps:>8.0f} {t_one:>13.3f} {t_step / t_one:>6.3f}"
        )


def step_study(rig: RigSpec) -> None:
    """Step size h x jump_substeps on a held step and on a worst-case random ZOH input.

    With the plant's settings before issue 24 (:data:`LEGACY`: the step split), the study
    behind its h = 2 ms and split of 8; :func:`split_study` is issue 24's.
    """
    rng = np.random.default_rng(0)
    n = 30
    random_u = np.column_stack([rng.uniform(-20, 20, n), rng.uniform(-200, 200, n)])
    piezo_u = random_u.copy()
    piezo_u[:, 0] = 0.0
    held = np.tile([V_M, 0.0], (round(DURATION / DT), 1))
    cases = {"40 V step 5 s": held, "random v_m,v_p 0.3 s": random_u, "random v_p 0.3 s": piezo_u}
    print("\nStep-size study: max error / max |reference| [theta, tip, v_oc] in %, and wall s")
    print("reference per case: h = 2e-5 s (random) or 1.25e-4 s (step), first step split in 16")
    refs = {}
    for name, u in cases.items():
        h_ref = 1.25e-4 if u is held else 2e-5
        refs[name] = _stepped(
            FemPlant(
                rig, step_size=h_ref, jump_substeps=16, modified_newton=False, newton_tolerance=1e-8
            ),
            u,
        )[1]
    print(f"{'h (s)':>7} {'split':>5}  " + "  ".join(f"{name:>30}" for name in cases))
    for h in (2e-3, 1e-3, 5e-4):
        for k in (1, 4, 8, 16):
            cells = []
            for name, u in cases.items():
                plant = FemPlant(rig, **{**LEGACY, "step_size": h, "jump_substeps": k})
                wall, out = _stepped(plant, u)
                e = 100 * _errors(out, refs[name])
                cells.append(f"{e[0]:6.3f} {e[1]:6.3f} {e[2]:6.3f} {wall:6.2f}s")
            print(f"{h:>7.1e} {k:>5}  " + "  ".join(f"{c:>30}" for c in cells))


def newton_study(rig: RigSpec) -> None:
    """Newton relative/absolute tolerance and modified vs full Newton at h = 2 ms, with the
    plant's settings before issue 24 (:data:`LEGACY`), as documented."""
    inputs = np.tile([V_M, 0.0], (round(DURATION / DT), 1))
    print("\nNewton study on the 40 V step (5 s, default h and mesh)")
    print("errors against the same h with full Newton at relative tolerance 1e-9")
    _, ref = _stepped(
        FemPlant(rig, **LEGACY, modified_newton=False, newton_tolerance=1e-9), inputs
    )
    print(
        f"{'rel tol':>8} {'abs tol':>8} {'Newton':>8} {'wall (s)':>8} {'its/step':>8} "
        f"{'jac/step':>8}  error [theta, tip, v_oc] %"
    )
    for rel in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7):
        for absolute in (1e-7, 1e-6):
            for modified in (True, False):
                plant = FemPlant(
                    rig,
                    **LEGACY,
                    newton_tolerance=rel,
                    newton_absolute_tolerance=absolute,
                    modified_newton=modified,
                )
                try:
                    wall, out = _stepped(plant, inputs)
                except Exception as err:  # a failing setting is a result of the study
                    print(
                        f"{rel:>8.0e} {absolute:>8.0e} {'mod' if modified else 'full':>8} "
                        f"failed: {err}"
                    )
                    continue
                stats = plant.solver_statistics()
                e = 100 * _errors(out, ref)
                print(
                    f"{rel:>8.0e} {absolute:>8.0e} {'mod' if modified else 'full':>8} "
                    f"{wall:>8.3f} {stats['newton_iterations'] / stats['steps']:>8.2f} "
                    f"{stats['jacobians'] / stats['steps']:>8.2f}  "
                    f"{e[0]:.2e} {e[1]:.2e} {e[2]:.2e}"
                )


def long_beam_rig() -> RigSpec:
    """Issue 12's 8 m aluminium beam: A = 7.3e-5 m^2, I = 8.2e-9 m^4 (2.0 x 36.7 mm).

    The films keep the paper's positions and are as wide as the beam (they may not be
    wider); everything else is the paper's rig.
    """
    thickness = math.sqrt(12 * 8.2e-9 / 7.3e-5)
    width = 7.3e-5 / thickness
    return RigSpec.paper().replace(
        beam={"length": 8.0, "width": width, "thickness": thickness},
        sensor={"width": width},
        actuator={"width": width},
    )


def long_beam() -> None:
    """The 8 m beam at 32 elements with default settings, against finer meshes and steps."""
    rig = long_beam_rig()
    beam = rig.beam
    exact = (
        math.sqrt(beam.bending_stiffness / beam.mass_per_length)
        * (clamped_free_roots(4) / beam.length) ** 2
    )
    print("\n8 m beam (A = 7.3e-5 m^2, I = 8.2e-9 m^4), default settings")
    print(f"clamped omega (15): {np.array2string(exact, precision=4)} rad/s")
    for n in (16, 32, 64, 128):
        plant = FemPlant(rig, n_elements=n)
        err = 100 * (plant.natural_frequencies("clamped", 4) / exact - 1)
        print(
            f"  {n:>3} elements: clamped error {np.array2string(err, precision=5)} %, "
            f"Newton absolute tolerance {plant.newton_absolute_tolerance:.2e}"
        )
    rng = np.random.default_rng(0)
    cases = {
        "40 V step, 3 s": np.tile([40.0, 0.0], (300, 1)),
        "v_p +/-200 V square, 1 s": np.array(
            [[0.0, 200.0 if (k // 25) % 2 == 0 else -200.0] for k in range(100)]
        ),
        "random v_m, v_p at the limits, 1 s": np.column_stack(
            [rng.uniform(-50, 50, 100), rng.uniform(-200, 200, 100)]
        ),
    }
    print("max error / max |reference| [theta, tip, v_oc], %")
    for name, inputs in cases.items():
        _, ref = _stepped(FemPlant(rig, n_elements=128), inputs)
        wall, out = _stepped(FemPlant(rig, n_elements=32), inputs)
        _, mid = _stepped(FemPlant(rig, n_elements=64), inputs)
        _, fine = _stepped(
            FemPlant(
                rig,
                n_elements=32,
                step_size=2.5e-4,
                jump_substeps=16,
                modified_newton=False,
                newton_tolerance=1e-8,
            ),
            inputs,
        )
        print(f"  {name} (32 elements: {wall:.2f} s wall)")
        for label, e in (
            ("32 vs 128 elements (mesh)", _errors(out, ref)),
            ("64 vs 128 elements (mesh)", _errors(mid, ref)),
            ("32 default vs 32 at h = 2.5e-4 s (time step)", _errors(out, fine)),
        ):
            print(f"    {label:<46} " + " ".join(f"{100 * v:.5f}" for v in e))


#: Real-time factor target with every imperfection on (issue 14).
IMPERFECT_TARGET = 8.0


def imperfect_rigs(rig: RigSpec) -> dict[str, RigSpec]:
    """The rig with each imperfection alone at its typical value, and all together."""
    items = {
        "amplifier (I3)": {"amplifier": TYPICAL_AMPLIFIER_DYNAMICS},
        "Coulomb friction (I4)": {"hub": TYPICAL_HUB_FRICTION},
        "gravity (I5)": {"gravity": STANDARD_GRAVITY},
        "film mechanics (I6)": {"film_mechanics": True},
    }
    rigs = {"none (paper)": rig}
    rigs.update({name: rig.replace(**change) for name, change in items.items()})
    every: dict = {}
    for change in items.values():
        every.update(change)
    rigs["all of I3-I6"] = rig.replace(**every)
    return rigs


class _TimedPlant:
    """A plant whose ``step`` calls are timed, wall and CPU (the rest is passed through)."""

    def __init__(self, plant: FemPlant) -> None:
        self._plant = plant
        self.seconds = 0.0
        self.cpu_seconds = 0.0
        self.commands: list[np.ndarray] = []  # not "inputs": the plant's signal names

    def __getattr__(self, name: str):
        return getattr(self._plant, name)

    def reset(self) -> None:
        self.seconds = self.cpu_seconds = 0.0
        self.commands = []
        self._plant.reset()

    def step(self, u: np.ndarray, dt: float) -> np.ndarray:
        self.commands.append(np.array(u, dtype=float))
        t0, c0 = time.perf_counter(), time.process_time()
        y = self._plant.step(u, dt)
        self.seconds += time.perf_counter() - t0
        self.cpu_seconds += time.process_time() - c0
        return y


def _open_loop_seconds(plant: FemPlant, inputs: np.ndarray) -> tuple[float, float]:
    """Wall and CPU time of ``step`` through ``inputs`` at DT after a reset, s."""
    timed = _TimedPlant(plant)
    timed.reset()
    for u in inputs:
        timed.step(u, DT)
    return timed.seconds, timed.cpu_seconds


def _paper_mpc() -> tuple[Any, Any]:
    """The paper's MPC (default tuning, designed on the paper's rig) and its setup."""
    from studies.paper import PaperSetup, make_paper_controllers

    setup = PaperSetup(rig=RigSpec.paper())  # the controller is the paper's, as designed
    return make_paper_controllers(setup)["mpc"], setup


def _closed_loop_run(plant: FemPlant, mpc: Any, setup: Any) -> tuple[float, float, np.ndarray]:
    """The paper's MPC positioning run (5 s) on ``plant``: wall and CPU plant time (s) and
    the commands the plant was given, shape (500, 2), V."""
    from studies import simulate

    timed = _TimedPlant(plant)
    simulate(timed, mpc, setup.reference, DURATION, setup.Ts, preview=setup.p)
    return timed.seconds, timed.cpu_seconds, np.array(timed.commands)


def _closed_loop_seconds(plant: FemPlant) -> tuple[float, float]:
    """Wall and CPU plant time of the paper's MPC positioning run (5 s) on ``plant``, s."""
    mpc, setup = _paper_mpc()
    return _closed_loop_run(plant, mpc, setup)[:2]


def imperfection_figures(rig: RigSpec, repeats: int) -> None:
    n_steps = round(DURATION / DT)
    inputs = np.tile([V_M, 0.0], (n_steps, 1))
    load = os.getloadavg()
    print(
        f"\nImperfections, 16 elements, 5 s, best of {repeats} (machine load "
        f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}); real-time factors from wall time and, "
        "in brackets, the process's CPU time (in the loop it includes the controller's BLAS "
        "threads spinning, so it can exceed the plant's own)"
    )
    print(
        f"{'imperfections':<24} {'40 V step (s)':>13} {'RT factor':>14} {'steps':>6} "
        f"{'MPC loop (s)':>12} {'RT factor':>14} {'steps':>6}"
    )
    worst = math.inf
    for name, imperfect in imperfect_rigs(rig).items():
        plant = FemPlant(imperfect)
        runs = [_open_loop_seconds(plant, inputs) for _ in range(repeats)]
        step_wall, step_cpu = min(r[0] for r in runs), min(r[1] for r in runs)
        steps_step = plant.solver_statistics()["steps"]
        runs = [_closed_loop_seconds(plant) for _ in range(repeats)]
        loop_wall, loop_cpu = min(r[0] for r in runs), min(r[1] for r in runs)
        steps_loop = plant.solver_statistics()["steps"]
        step_rt = f"{DURATION / step_wall:.1f} ({DURATION / step_cpu:.1f})"
        loop_rt = f"{DURATION / loop_wall:.1f} ({DURATION / loop_cpu:.1f})"
        print(
            f"{name:<24} {step_wall:>13.3f} {step_rt:>14} {steps_step:>6} "
            f"{loop_wall:>12.3f} {loop_rt:>14} {steps_loop:>6}"
        )
        if name.startswith("all"):
            worst = DURATION / max(step_wall, loop_wall)
    verdict = "PASS" if worst >= IMPERFECT_TARGET else "FAIL"
    print(f"all on: {worst:.1f} x real time, wall (target >= {IMPERFECT_TARGET:g}): {verdict}")


# ---------------------------------------------------------------------------------------
# Issue 24: today's default against the shipped one, change by change, in one run
# ---------------------------------------------------------------------------------------
#: The plant before issue 24 ("today's default" of the issue), every setting spelled out,
#: run on Exudyn's regular module.
LEGACY: dict[str, Any] = dict(LEGACY_SOLVER_SETTINGS)
#: Issue 24's changes, each added to those above it: label, plant keywords over LEGACY
#: (None: the shipped defaults, no keyword at all), Exudyn module.
CHANGES: tuple[tuple[str, dict[str, Any] | None, str], ...] = (
    ("today's default", {}, "regular"),
    ("+ reuseAnalyzedPattern", {"reuse_pattern": True}, "regular"),
    ("+ Jacobian rule", {"reuse_pattern": True, "jacobian_update_angle": 2.5e-3}, "regular"),
    (
        "+ reduced integration",
        {"reuse_pattern": True, "jacobian_update_angle": 2.5e-3, "reduced_integration": True},
        "regular",
    ),
    ("+ split/step (= defaults)", None, "regular"),
    ("+ exudynCPPfast (shipped)", None, "fast"),
)
STEP_TARGET = (25.0, 0.6)  # 40 V step: real-time factor at least, time ratio at most
LOOP_TARGET = (22.0, 0.9)  # MPC loop: the same
#: Accuracy contract, max error / max |reference|, and its reference (docs/fem_plant.md).
CONTRACT = ACCURACY_CONTRACT
REFERENCE: dict[str, Any] = dict(CONVERGED_REFERENCE_SETTINGS)


def _plant_keywords(changes: dict[str, Any] | None) -> dict[str, Any]:
    return {} if changes is None else {**LEGACY, **changes}


def _worker(conn: Any) -> None:
    """Time plants on request, in a process whose Exudyn module the parent chose.

    Receives ``(kind, label, keywords)`` with kind "step" (5 s of the 40 V step) or "loop"
    (the paper's MPC, 5 s); answers ``(wall s, cpu s, solver statistics, module,
    commands or None)``; None ends it.
    """
    rig = RigSpec.paper()
    inputs = np.tile([V_M, 0.0], (round(DURATION / DT), 1))
    plants: dict[str, FemPlant] = {}
    mpc = None
    while (task := conn.recv()) is not None:
        kind, label, keywords = task
        if label not in plants:
            plants[label] = FemPlant(rig, **keywords)
        plant = plants[label]
        commands = None
        if kind == "step":
            wall, cpu = _open_loop_seconds(plant, inputs)
        else:
            if mpc is None:
                mpc, setup = _paper_mpc()
            wall, cpu, commands = _closed_loop_run(plant, mpc, setup)
        conn.send((wall, cpu, plant.solver_statistics(), plant.exudyn_module, commands))


def _start_workers() -> dict[str, tuple[Any, Any]]:
    """One spawned worker per Exudyn module (the switch is read at its first import)."""
    from fem_plant.exudyn_module import FAST_ENVIRONMENT_VARIABLE

    ctx = mp.get_context("spawn")
    workers = {}
    before = os.environ.get(FAST_ENVIRONMENT_VARIABLE)
    try:
        for module, flag in (("regular", "0"), ("fast", "1")):
            os.environ[FAST_ENVIRONMENT_VARIABLE] = flag  # the child inherits it at spawn
            parent, child = ctx.Pipe()
            process = ctx.Process(target=_worker, args=(child,), daemon=True)
            process.start()
            workers[module] = (parent, process)
    finally:
        if before is None:
            os.environ.pop(FAST_ENVIRONMENT_VARIABLE, None)
        else:
            os.environ[FAST_ENVIRONMENT_VARIABLE] = before
    return workers


def issue24_figures(repeats: int) -> np.ndarray:
    """Time every row of :data:`CHANGES` on both runs; returns the shipped loop's commands."""
    load = os.getloadavg()
    print(
        f"Issue 24: 5 s of the {V_M:g} V motor step and 5 s of the paper's MPC loop (plant "
        f"time only), 16 elements unless the row says; best of {repeats}, the rows taking "
        f"turns run by run (load {load[0]:.2f} {load[1]:.2f} {load[2]:.2f})"
    )
    workers = _start_workers()
    best: dict[tuple[str, str], tuple[float, float, dict, str]] = {}
    commands = None
    try:
        for _ in range(repeats):
            for label, changes, module in CHANGES:
                conn = workers[module][0]
                for kind in ("step", "loop"):
                    conn.send((kind, label, _plant_keywords(changes)))
                    wall, cpu, stats, name, cmds = conn.recv()
                    if (label, kind) not in best or wall < best[(label, kind)][0]:
                        best[(label, kind)] = (wall, cpu, stats, name)
                    if cmds is not None and label == CHANGES[-1][0]:
                        commands = cmds
    finally:
        for conn, process in workers.values():
            conn.send(None)
            process.join(timeout=10)
    load = os.getloadavg()
    print(
        f"{'configuration':<28} {'module':<14} | {'40 V step':>8} {'RT':>5} {'ratio':>6} "
        f"{'steps':>5} {'it/st':>5} {'jac/st':>6} | {'MPC loop':>8} {'RT':>5} {'ratio':>6} "
        f"{'steps':>5} {'it/st':>5} {'jac/st':>6}"
    )
    today = CHANGES[0][0]
    for label, _, _ in CHANGES:
        cells = []
        for kind in ("step", "loop"):
            wall, cpu, stats, name = best[(label, kind)]
            cells.append(
                f"{wall:>7.3f}s {DURATION / wall:>5.1f} {wall / best[(today, kind)][0]:>6.3f} "
                f"{stats['steps']:>5} {stats['newton_iterations'] / stats['steps']:>5.2f} "
                f"{stats['jacobians'] / stats['steps']:>6.2f}"
            )
        print(f"{label:<28} {name:<14} | {cells[0]} | {cells[1]}")
    print(f"(load at the end {load[0]:.2f} {load[1]:.2f} {load[2]:.2f})")
    shipped = CHANGES[-1][0]
    for kind, what, (rt_min, ratio_max) in (
        ("step", "40 V step", STEP_TARGET),
        ("loop", "MPC loop", LOOP_TARGET),
    ):
        wall = best[(shipped, kind)][0]
        rt, ratio = DURATION / wall, wall / best[(today, kind)][0]
        verdict = "PASS" if rt >= rt_min and ratio <= ratio_max else "FAIL"
        print(
            f"target {what}: {rt:.1f} x real time (>= {rt_min:g}), {ratio:.3f} of today's "
            f"default's time (<= {ratio_max:g}): {verdict}"
        )
    return commands


def accuracy_contract(commands: np.ndarray) -> None:
    """Reference errors of today's default and the shipped plant (40 V step, MPC replay)."""
    rig = RigSpec.paper()
    cases = {
        "40 V step": np.tile([V_M, 0.0], (round(DURATION / DT), 1)),
        "MPC replay": commands,
    }
    print(
        "\nAccuracy contract: max error / max |reference| in % [theta, tip, v_oc]; reference "
        "32 elements, h = 1.25e-4 s, 16-piece step split, full Newton 1e-8, full integration"
    )
    print("(the MPC's own commands, recorded in the loop on the shipped plant, replayed open loop)")
    limits = [100 * CONTRACT[k] for k in OUTPUTS]
    print(f"contract: theta {limits[0]:g} %, tip {limits[1]:g} %, v_oc {limits[2]:g} %")
    plants = {"today's default": FemPlant(rig, **LEGACY), "shipped": FemPlant(rig)}
    for case, inputs in cases.items():
        _, ref = _stepped(FemPlant(rig, **REFERENCE), inputs)
        for label, plant in plants.items():
            e = _errors(_stepped(plant, inputs)[1], ref)
            ok = all(v <= CONTRACT[k] for k, v in zip(OUTPUTS, e, strict=True))
            print(
                f"  {case:<11} {label:<16} "
                + ", ".join(f"{k} {100 * v:.4f} %" for k, v in zip(OUTPUTS, e, strict=True))
                + ("  within" if ok else "  OUTSIDE")
            )


def split_study(rig: RigSpec, commands: np.ndarray) -> None:
    """The post-jump split, step size and mesh behind the defaults (issue 24), and the
    model change of reduced integration and the Jacobian rule's threshold."""
    cases = {
        "40 V step": np.tile([V_M, 0.0], (round(DURATION / DT), 1)),
        "MPC replay": commands,
    }
    refs = {name: _stepped(FemPlant(rig, **REFERENCE), u)[1] for name, u in cases.items()}
    shipped = {"reuse_pattern": True, "jacobian_update_angle": 2.5e-3, "reduced_integration": True}
    rows: list[tuple[str, dict[str, Any]]] = [("today's default", dict(LEGACY))]
    for h, n_split in ((2e-3, 8), (2e-3, 16), (2.5e-3, 16), (2.5e-3, 20), (2.5e-3, 24)):
        for split, scale in (("step", None), ("first", None), ("first", (0.1, 0.4))):
            if split == "step" and n_split > 16:
                continue
            label = f"h={1e3 * h:g} ms {split}/{n_split} scale={scale}"
            rows.append(
                (
                    label,
                    {
                        **LEGACY,
                        **shipped,
                        "step_size": h,
                        "jump_split": split,
                        "jump_substeps": n_split,
                        "jump_scale": scale,
                    },
                )
            )
    for scale in ((0.05, 0.2), (0.2, 0.8), (1.0, 4.0)):
        rows.append((f"shipped, scale={scale}", {"jump_scale": scale}))
    for n in (12, 14):
        rows.append((f"shipped, {n} elements", {"n_elements": n}))
    print(
        "\nSplit study: max error / max |reference| in % [theta, tip, v_oc], integrator "
        "steps, wall s (one run each); reference as for the contract"
    )
    for label, keywords in rows:
        cells = []
        for name, u in cases.items():
            plant = FemPlant(rig, **keywords)
            wall, out = _stepped(plant, u)
            e = 100 * _errors(out, refs[name])
            cells.append(
                f"{name}: {e[0]:.4f} {e[1]:.3f} {e[2]:.3f} "
                f"{plant.solver_statistics()['steps']:>5} {wall:.2f}s"
            )
        print(f"  {label:<40} " + " | ".join(cells))

    print("\nReduced integration (useReducedOrderIntegration): change of the shipped plant's")
    print("response against full integration (0), max error / max |full| in %")
    for name, u in cases.items():
        full = _stepped(FemPlant(rig, reduced_integration=False), u)[1]
        for order in (1, 2):
            plant = FemPlant(rig)
            if order == 2:  # not offered by FemPlant: set on the stepping system's elements
                mbs = plant._sys.mbs
                for item in range(mbs.systemData.NumberOfObjects()):
                    if mbs.GetObject(item)["objectType"] == "ANCFCable2D":
                        mbs.SetObjectParameter(item, "useReducedOrderIntegration", 2)
                mbs.Assemble()  # _stepped's reset initialises the solver again
            e = 100 * _errors(_stepped(plant, u)[1], full)
            print(f"  {name:<11} order {order}: {e[0]:.2e} {e[1]:.2e} {e[2]:.2e}")

    print("\nJacobian rule threshold (jacobian_update_angle, rad a step), shipped plant, best of 3")
    for angle in (None, 1e-3, 2.5e-3, 5e-3, 0.0):
        plant = FemPlant(rig, jacobian_update_angle=angle)
        cells = []
        for name, u in cases.items():
            wall = min(_stepped(plant, u)[0] for _ in range(3))
            stats = plant.solver_statistics()
            cells.append(
                f"{name}: {DURATION / wall:5.1f} x, {stats['jacobians'] / stats['steps']:.2f} "
                "jac/step"
            )
        print(f"  {angle!s:<8} " + " | ".join(cells))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="timing repeats (best taken)")
    parser.add_argument("--study", action="store_true", help="also the studies behind defaults")
    parser.add_argument("--meshes", action="store_true", help="also 8/16/32 elements' costs")
    parser.add_argument("--long-beam", action="store_true", help="also the 8 m beam's accuracy")
    parser.add_argument(
        "--imperfections", action="store_true", help="also the imperfections' speed"
    )
    parser.add_argument(
        "--imperfections-only", action="store_true", help="only the imperfections' speed"
    )
    args = parser.parse_args()
    rig = RigSpec.paper()
    if args.imperfections_only:
        imperfection_figures(rig, args.repeats)
        return
    commands = issue24_figures(args.repeats)
    accuracy_contract(commands)
    if args.meshes:
        main_figures(rig, args.repeats)
    if args.imperfections:
        imperfection_figures(rig, args.repeats)
    if args.long_beam:
        long_beam()
    if args.study:
        split_study(rig, commands)
        step_study(rig)
        newton_study(rig)


if __name__ == "__main__":
    main()
