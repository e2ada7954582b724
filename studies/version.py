"""The model version: what a stored case result was simulated with, bumped on purpose.

A mismatch study's results are cached by case (``cases/<id>.json`` with its trajectory):
the case id says *what* was run (:mod:`studies.run_id`), :data:`MODEL_VERSION` says *with
which models*: the FEM truth, the reduced model, the controllers and the closed loop
(``fem_plant``, ``reduced_model``, ``mpc`` and the simulating part of ``studies``). A
stored result of another version is simulated again on resume; editing a comment, a
docstring, the runner, the report or a metric does not touch it (metrics are evaluated from
the saved trajectories: ``studies.mismatch.case.evaluation_key``).

Bump it in the commit that changes any simulated number (a solver setting, a default, a
model term, a controller default), and say what changed below. ``tests/test_model_version.py``
fails when a reference run's numbers change while the version stays.

History
-------
1 (2026-12-24)
    The version of the models, controllers and loop of main at the introduction of the
    version (the results of the six shipped studies of 2026-12-21, re-run identical in every
    non-timing value).
2 (2026-12-24)
    The FEM truth's solver settings of issue 24 (docs/fem_plant.md): sparse pattern reuse,
    a Jacobian every step while the hub turns fast, reduced integration of the cable
    elements, the fast Exudyn module, the first step after an input jump split by the
    jump's size. FEM numbers move within the accuracy contract (tip and v_oc within 0.12 %
    of a converged reference); the reduced process and the controllers are unchanged.
3 (2026-12-24)
    The FEM truth integrates an amplifier's slew ramp that ends inside a plant step with a
    step boundary at the ramp's end and at least ``RAMP_STEPS`` steps over it
    (``fem_plant.plant``): the typical piezo amplifier's 0.4 ms ramp had been applied as if
    it lasted 1.1 ms. Only FEM runs with a finite slew rate change (the shipped study
    ``imperfections``); against the FEM's exactly stepped linearization the typical
    amplifier's error falls from 1.13 to 0.30 % of v_oc (docs/fem_plant.md). And, in the
    same version, the MPC's design procedure of issue 21 (studies.mpc_design,
    docs/controller.md, "The design procedure"): the horizon p derived by G5's rule, the
    motor move weight and filter noise on the predictor rig's own scale, the predicted tip
    deflection priced on a rig without a vibration sensor (with the whole tail as terminal
    cost), inputs without effect dropped. The paper's rig is unchanged bit for bit (p = 70,
    factor 1); a case whose predictor rig differs from it (errors in EI, J_h, friction,
    k_u, density or tip mass; another motor; no film) gets another design: 44 of the 45 MPC
    cases of ei_jh_grid, 100 of 101 of monte_carlo, all 8 of manoeuvre_speed (k_u x 5) and
    the film-mechanics case of imperfections; modes_coupling and static_correction
    unchanged.
"""

from __future__ import annotations

__all__ = ["MODEL_VERSION"]

MODEL_VERSION = 3
