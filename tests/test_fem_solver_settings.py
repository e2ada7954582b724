"""The FEM plant's solver settings of issue 24: what each one may and may not change.

References: the regular Exudyn module (for the fast one), the same plant with the setting
off (pattern reuse, reduced integration, the Jacobian rule), the rule's own definition
(per ``SolveSteps`` call, hub rotation per step against ``jacobian_update_angle``), and a
fine, converged reference for the accuracy contract (docs/fem_plant.md, "Accuracy
contract": tip and v_oc within 0.12 %, theta within 0.01 % of each signal's maximum, on
the 40 V motor step and on the MPC's own commands replayed open loop).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("exudyn")

from fem_plant import InputError, RigSpec
from fem_plant.exudyn_module import (
    FAST_ENVIRONMENT_VARIABLE,
    FAST_MODULE,
    REGULAR_MODULE,
    wants_fast,
)
from fem_plant.plant import (
    ACCURACY_CONTRACT,
    CONVERGED_REFERENCE_SETTINGS,
    LEGACY_SOLVER_SETTINGS,
    FemPlant,
)

DT = 0.01  # s, the loop's sample time (G5)
KEYS = ("theta", "tip_deflection", "v_oc")

#: The plant as it was before issue 24 (docs/fem_plant.md, "Solver settings").
LEGACY = LEGACY_SOLVER_SETTINGS


def _run(plant: FemPlant, inputs: np.ndarray) -> np.ndarray:
    """Reset, step through ``inputs`` (N, 2) at DT; rows of [theta, tip, v_oc]."""
    plant.reset()
    out = np.empty((len(inputs), len(KEYS)))
    for k, u in enumerate(inputs):
        plant.step(u, DT)
        out[k] = [plant.signals[name] for name in KEYS]
    return out


def _errors(out: np.ndarray, ref: np.ndarray) -> np.ndarray:
    return np.max(np.abs(out - ref), axis=0) / np.max(np.abs(ref), axis=0)


def _mixed_inputs(n: int, seed: int = 1) -> np.ndarray:
    """0.2 s of the 40 V step (the hub spins up), then random jumps at the limits."""
    rng = np.random.default_rng(seed)
    u = np.column_stack([rng.uniform(-50, 50, n), rng.uniform(-200, 200, n)])
    u[:20] = [40.0, 0.0]
    return u


# ---------------------------------------------------------------------------------------
# The accuracy contract
# ---------------------------------------------------------------------------------------
#: Max error / max |reference| allowed, and the reference (docs/fem_plant.md).
CONTRACT = ACCURACY_CONTRACT
REFERENCE = CONVERGED_REFERENCE_SETTINGS


def _mpc_commands(rig: RigSpec, duration: float) -> np.ndarray:
    """The paper's MPC (default tuning) positioning the default plant: its commands, V."""
    from studies import simulate
    from studies.paper import PaperSetup, make_paper_controllers

    setup = PaperSetup(rig=rig)
    commands: list[np.ndarray] = []
    plant = FemPlant(rig)

    class Recording:
        def __getattr__(self, name: str):
            return getattr(plant, name)

        def step(self, u: np.ndarray, dt: float) -> np.ndarray:
            commands.append(np.array(u, dtype=float))
            return plant.step(u, dt)

    mpc = make_paper_controllers(setup)["mpc"]
    preview = mpc.design.p  # type: ignore[attr-defined]  # the derived p (70), as before
    run = simulate(Recording(), mpc, setup.reference, duration, setup.Ts, preview=preview)
    assert run.error is None
    return np.array(commands)


def _check_contract(
    paper_rig: RigSpec, duration: float
) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Assert the shipped plant within the contract; return each case's (inputs, reference)."""
    cases = {
        "40 V step": np.tile([40.0, 0.0], (round(duration / DT), 1)),
        "MPC replay": _mpc_commands(paper_rig, duration),
    }
    refs = {}
    for case, inputs in cases.items():
        ref = refs[case] = _run(FemPlant(paper_rig, **REFERENCE), inputs)
        err = _errors(_run(FemPlant(paper_rig), inputs), ref)
        for key, e in zip(KEYS, err, strict=True):
            assert e <= CONTRACT[key], (case, key, e)
    return {case: (cases[case], refs[case]) for case in cases}


def test_accuracy_contract_on_one_second(paper_rig):
    # 1 s of the 40 V step and of the MPC's own commands (the move's acceleration, its
    # largest jumps and the first vibration cycles), replayed open loop. Measured, % of
    # each signal's maximum [theta, tip, v_oc]: step 0.0084, 0.055, 0.066; replay 0.0089,
    # 0.088, 0.087. The plant before issue 24 (LEGACY) is 0.0178, 0.173, 0.171 off on the
    # replay: outside the contract, which the test checks (the contract tells them apart).
    inputs, ref = _check_contract(paper_rig, 1.0)["MPC replay"]
    legacy = _errors(_run(FemPlant(paper_rig, **LEGACY), inputs), ref)
    assert legacy[1] > CONTRACT["tip_deflection"] and legacy[2] > CONTRACT["v_oc"], legacy


@pytest.mark.slow
def test_accuracy_contract_on_five_seconds(paper_rig):
    # The benchmark's run: 5 s (measured 0.0014, 0.055, 0.066 % on the step and 0.0081,
    # 0.088, 0.087 % on the replay).
    _check_contract(paper_rig, 5.0)


# ---------------------------------------------------------------------------------------
# Exudyn's fast module
# ---------------------------------------------------------------------------------------
_SCRIPT = """
import json
import numpy as np
from fem_plant.plant import (
    ACCURACY_CONTRACT,
    CONVERGED_REFERENCE_SETTINGS,
    LEGACY_SOLVER_SETTINGS,
    FemPlant,
)
from fem_plant.rig import RigSpec

rng = np.random.default_rng(1)
plant = FemPlant(RigSpec.paper())
out = []
for k in range(40):
    u = [40.0, 0.0] if k < 20 else [rng.uniform(-50, 50), rng.uniform(-200, 200)]
    plant.step(u, 0.01)
    out.append([plant.signals[n] for n in ("theta", "tip_deflection", "v_oc")])
print(json.dumps({"module": plant.exudyn_module, "out": out,
                  "stats": plant.solver_statistics()}))
"""


def _in_subprocess(fast: str) -> dict:
    env = dict(os.environ, **{FAST_ENVIRONMENT_VARIABLE: fast})
    env.pop("EXUDYN_MODULE", None)
    done = subprocess.run(
        [sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, check=True
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_fast_module_gives_the_regular_modules_results():
    # Reference: the regular module, same plant and inputs (0.2 s spinning up at 40 V, then
    # random jumps at the limits: both Newton regimes and the Jacobian rule). One module per
    # process, so each runs in its own interpreter. Same Newton iterations and Jacobians,
    # outputs equal to round-off (measured 1.1e-12 of the signals' maxima; the fast module
    # has AVX2 and no range checks, so the sums are ordered differently).
    regular, fast = _in_subprocess("0"), _in_subprocess("1")
    assert regular["module"] == REGULAR_MODULE
    if fast["module"] != FAST_MODULE:
        pytest.skip("exudynCPPfast is not available here (no AVX2)")
    assert fast["stats"] == regular["stats"]
    a, b = np.array(regular["out"]), np.array(fast["out"])
    assert np.all(_errors(b, a) < 1e-10)


def test_fast_switch_is_validated():
    assert wants_fast({}) is True
    assert wants_fast({FAST_ENVIRONMENT_VARIABLE: " 0 "}) is False
    assert wants_fast({FAST_ENVIRONMENT_VARIABLE: "Yes"}) is True
    with pytest.raises(InputError, match=r"FLEXLINK_EXUDYN_FAST must be 1 .* got 'maybe'"):
        wants_fast({FAST_ENVIRONMENT_VARIABLE: "maybe"})


# ---------------------------------------------------------------------------------------
# The Jacobian rule
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize(("factor", "per_step"), [(0.8, False), (1.25, True)])
def test_jacobian_rule_switches_at_the_angle(paper_rig, factor, per_step):
    # The rule: a SolveSteps call takes a Jacobian every step when |theta_rate| h exceeds
    # jacobian_update_angle (the rate at the call's start). A hub driven at a constant rate
    # a fifth below or a quarter above the threshold (no post-jump split, so every step is
    # h = 2 ms): above, every step gets its own Jacobian (Exudyn's counter equals the
    # steps); below, none is forced, and modified Newton keeps some of its Jacobians.
    rate = factor * 2.5e-3 / 2e-3
    plant = FemPlant(
        paper_rig,
        drive="prescribed",
        hub_angle=lambda t: rate * t,
        hub_rate=lambda t: rate,
        jump_split="step",
        jump_substeps=1,
        jacobian_update_angle=2.5e-3,
    )
    plant.reset()  # at the prescribed rate from the start
    for _ in range(10):
        plant.step([0.0, 50.0], DT)
    stats = plant.solver_statistics()
    steps, jacobians = stats["steps"], stats["jacobians"]
    assert steps == 10 * round(DT / plant.step_size)
    if per_step:
        assert stats["per_step_jacobian_steps"] == steps
        assert jacobians == steps
    else:
        assert stats["per_step_jacobian_steps"] == 0
        assert jacobians < steps


def test_jacobian_rule_and_pattern_reuse_change_only_newton_round_off(paper_rig):
    # Reference: the same plant with both off. The pattern reuse changes no number beyond
    # round-off (the same factorization; measured: identical); the rule changes when
    # Jacobians are taken and tightens the tolerance where it takes them, so results move
    # by the Newton error only (measured 1.1e-7 of v_oc's maximum on this input, 2.4e-8 of
    # the tip's; the accuracy contract is 1.2e-3).
    inputs = _mixed_inputs(40)
    base = _run(FemPlant(paper_rig, jacobian_update_angle=None, reuse_pattern=False), inputs)
    reuse = _run(FemPlant(paper_rig, jacobian_update_angle=None, reuse_pattern=True), inputs)
    assert np.all(_errors(reuse, base) < 1e-12)
    ruled = _run(FemPlant(paper_rig, reuse_pattern=True), inputs)
    assert np.all(_errors(ruled, base) < 1e-5)


# ---------------------------------------------------------------------------------------
# Reduced integration
# ---------------------------------------------------------------------------------------
def test_reduced_integration_is_exact_for_the_linearized_beam(paper_rig):
    # Gauss order 3 integrates the bending virtual work of the straight cubic element
    # exactly (its curvature is linear), and order 7 the axial one: the frequencies are
    # those of the fully integrated element to the eigen analysis' own noise (Exudyn
    # differentiates numerically; measured 2.1e-9 clamped, 3.7e-7 on the free hub's first
    # mode, where the near-zero rigid mode's noise enters, docs/fem_plant.md "Gravity").
    full = FemPlant(paper_rig, reduced_integration=False)
    reduced = FemPlant(paper_rig, reduced_integration=True)
    for hub, rtol in (("clamped", 1e-8), ("free", 1e-6)):
        np.testing.assert_allclose(
            reduced.natural_frequencies(hub, 6), full.natural_frequencies(hub, 6), rtol=rtol
        )
    assert reduced.omega_1 == pytest.approx(full.omega_1, rel=1e-8)


def test_reduced_integration_changes_the_nonlinear_response_within_the_contract(paper_rig):
    # Reference: the same plant with full integration. On the 40 V step (the hub at 2 to
    # 3 rad/s: centrifugal stiffening, foreshortening) and random jumps at the limits the
    # change stays far inside the contract's 1.2e-3 (measured 2.9e-7 of the tip's maximum,
    # 3.6e-7 of v_oc's).
    inputs = _mixed_inputs(40)
    full = _run(FemPlant(paper_rig, reduced_integration=False), inputs)
    reduced = _run(FemPlant(paper_rig, reduced_integration=True), inputs)
    assert np.all(_errors(reduced, full) < 1e-5)


# ---------------------------------------------------------------------------------------
# The post-jump split
# ---------------------------------------------------------------------------------------
def test_split_follows_the_jump_size(paper_rig):
    # k = ceil(jump_substeps * max(|d_m| / s_m, |d_p| / s_p)), between 1 and jump_substeps.
    plant = FemPlant(paper_rig, jump_substeps=16, jump_scale=(0.1, 0.4))
    assert plant._jump_pieces(0.1, 0.0) == 16
    assert plant._jump_pieces(40.0, 200.0) == 16
    assert plant._jump_pieces(0.05, 0.0) == 8
    assert plant._jump_pieces(0.0, -0.1) == 4
    assert plant._jump_pieces(1e-6, 1e-6) == 1
    assert plant._jump_pieces(0.01, 0.2) == 8  # the larger ratio decides
    assert FemPlant(paper_rig, jump_scale=None)._jump_pieces(1e-9, 0.0) == plant.jump_substeps


def test_first_step_split_takes_one_short_step_after_a_jump(paper_rig):
    # "first": after a full jump one step of h / 16 and then steps of at most 8 times it
    # (MAX_STEP_GROWTH); a jump below the scale's 1/16 takes no extra step at all.
    plant = FemPlant(paper_rig, jump_substeps=16, jump_scale=(0.1, 0.4))
    h = plant.step_size
    steps: list[float] = []
    plant._advance = lambda t0, t1, n: steps.extend([(t1 - t0) / n] * n)
    plant._read_state = lambda: None
    plant.step([40.0, 0.0], DT)
    assert steps[0] == pytest.approx(h / 16)
    assert max(steps[1:]) <= 8 * h / 16 * (1 + 1e-12)
    assert sum(steps) == pytest.approx(DT)
    for _ in range(3):  # held: the steps grow back to h
        plant.step([40.0, 0.0], DT)
    steps.clear()
    plant.step([40.0 + 1e-3, 0.0], DT)  # k = 1: no split
    assert steps == pytest.approx([h] * round(DT / h))


def test_friction_rig_keeps_the_step_split(paper_rig):
    # The stick-slip bristle's velocity transient (0.27 ms) must be resolved after every
    # torque jump, small ones included (docs/fem_plant.md): the rig with Coulomb friction
    # takes the plant's split before issue 24, the whole first step_size in 8 pieces after
    # every change.
    from fem_plant import TYPICAL_HUB_FRICTION

    plant = FemPlant(paper_rig.replace(hub=TYPICAL_HUB_FRICTION))
    assert (plant.jump_split, plant.jump_substeps, plant.jump_scale) == ("step", 8, None)
    plant = FemPlant(paper_rig)
    assert (plant.jump_split, plant.jump_substeps, plant.jump_scale) == ("first", 16, (0.1, 0.4))
    plant = FemPlant(paper_rig, jump_split="step")
    assert (plant.jump_substeps, plant.jump_scale) == (8, None)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (
            {"jump_split": "zone"},
            r"jump_split must be one of \('first', 'step'\) or None, got 'zone'",
        ),
        ({"jump_scale": (0.1,)}, r"jump_scale must be None or a pair \[v_m, v_p\] in V"),
        ({"jump_scale": "auto"}, r'jump_scale must be None, "default" or a pair .*got \'auto\''),
        ({"jump_scale": (0.1, -1.0)}, r"jump_scale\[1\] must be positive .*got -1.0"),
        ({"jump_scale": "0.1"}, r'jump_scale must be None, "default" or a pair'),
        ({"jacobian_update_angle": -1e-3}, r"jacobian_update_angle must be >= 0 .*-0.001"),
        ({"jacobian_update_angle": "x"}, r"jacobian_update_angle must be a real number in rad"),
        ({"reuse_pattern": 1}, r"reuse_pattern must be True or False, got 1"),
        ({"reduced_integration": "yes"}, r"reduced_integration must be True or False, got 'yes'"),
    ],
)
def test_new_options_are_validated(paper_rig, kwargs, match):
    with pytest.raises(InputError, match=match):
        FemPlant(paper_rig, **kwargs)


# ---------------------------------------------------------------------------------------
# Stability of the first-step split's sample patterns (docs/fem_plant.md, "Step-size
# changes"): generalized-alpha's unresolved modes under the plant's own step sequences
# ---------------------------------------------------------------------------------------
def _alpha_step(omega: float, h: float, rho: float = 0.9) -> np.ndarray:
    """One Arnold-Bruls generalized-alpha step of x'' = -omega^2 x, in (omega x, v, a/omega).

    The recursion Exudyn integrates with (index-3 form): Newmark updates with the
    algorithmic acceleration a, ``(1 - a_m) a1 + a_m a0 = (1 - a_f) x''1 + a_f x''0``.
    """
    a_m, a_f = (2 * rho - 1) / (rho + 1), rho / (rho + 1)
    gamma = 0.5 + a_f - a_m
    beta = 0.25 * (gamma + 0.5) ** 2
    w2 = omega * omega
    c = (1 - a_m) + (1 - a_f) * w2 * h * h * beta
    acc = np.array([-w2, -(1 - a_f) * w2 * h, -(1 - a_f) * w2 * h * h * (0.5 - beta) - a_m]) / c
    x = np.array([1.0, h, h * h * (0.5 - beta)]) + h * h * beta * acc
    v = np.array([0.0, 1.0, h * (1 - gamma)]) + h * gamma * acc
    scale = np.diag([omega, 1.0, 1.0 / omega])
    return scale @ np.vstack([x, v, acc]) @ np.linalg.inv(scale)


def _growth_per_sample(steps: list[float], n_samples: int, omega: float) -> float:
    """Asymptotic amplification a sample (top Lyapunov exponent of the step products)."""
    state, log_norm, skip = np.eye(3), 0.0, len(steps) // 4
    for i, h in enumerate(steps):
        state = _alpha_step(omega, h) @ state
        norm = np.linalg.norm(state)
        state /= norm
        if i >= skip:
            log_norm += np.log(norm)
    return float(np.exp(log_norm / (n_samples * (len(steps) - skip) / len(steps))))


def test_first_step_split_patterns_do_not_amplify_unresolved_modes(paper_rig):
    # Reference: the linear analysis behind MAX_STEP_GROWTH (undamped modes omega h >> 1,
    # the cable's axial modes from 7.9e3 rad/s; the 8.03 ms delay's pattern grew them
    # 1.37-fold a sample and Newton failed). The plant's own step sequences for full jumps
    # every sample (+-50 V, +-200 V alternating, each split in 16) and for jumps of random
    # size, in 10 ms and 1 ms calls and behind delays of 2e-6 s, 3e-5 s, 8.03 ms and
    # Ts - 2e-6 s: every mode from 5e3 to 1e8 rad/s decays (measured at most 0.951 a
    # sample; without the growth rule the delayed full jumps grow them 1.32 to 23 times a
    # sample, so the rule is what this checks).
    rng = np.random.default_rng(3)
    n = 60
    jumps = 10 ** rng.uniform(-4, np.log10(50), (n, 2)) * rng.choice([-1, 1], (n, 2))
    sequences = {
        "full": np.array([[50.0, 200.0] if k % 2 == 0 else [-50.0, -200.0] for k in range(n)]),
        "random": np.clip(np.cumsum(jumps * [1.0, 4.0], axis=0), [-50, -200], [50, 200]),
    }

    def steps_of(inputs, calls):
        plant = FemPlant(paper_rig, n_elements=4)
        steps: list[float] = []
        plant._advance = lambda t0, t1, k: steps.extend([(t1 - t0) / k] * k)
        plant._read_state = lambda: None
        previous = np.zeros(2)
        for u in inputs:
            for u_piece, dt in calls(previous, u):
                plant.step(u_piece, dt)
            previous = u
        return steps

    def delayed(d):
        return lambda p, u: [(p, d), (u, DT - d)]

    patterns = {
        "10 ms": lambda p, u: [(u, DT)],
        "1 ms": lambda p, u: [(u, DT / 10)] * 10,
        "delay 2e-6 s": delayed(2e-6),
        "delay 3e-5 s": delayed(3e-5),
        "delay 8.03 ms": delayed(8.03e-3),
        "delay Ts - 2e-6 s": delayed(DT - 2e-6),
    }
    for which, inputs in sequences.items():
        for name, calls in patterns.items():
            steps = steps_of(inputs, calls)
            for omega in np.logspace(np.log10(5e3), 8, 6):
                assert _growth_per_sample(steps, n, omega) < 0.99, (which, name, omega)
