"""The closed-form statics of the clamped beam (reduced_model.statics), against references.

References that share nothing with the implementation: textbook cantilever formulas, the
values of docs/modeling.md R, the modal series of many clamped-free modes (a different method
that converges to the same solution), and the linearized finite-element truth.
"""

from __future__ import annotations

import numpy as np
import pytest

from fem_plant.rig import RigSpec
from reduced_model import AssumedModesModel, CantileverStatics


def test_moment_pair_matches_modeling_reference_values(paper_rig: RigSpec) -> None:
    # docs/modeling.md R: 200 V on the actuator bend the clamped beam to -7.439 mm and give
    # -4.656 mV on the sensor; printed to 4 digits, so 1e-4 relative.
    tip, v_oc = 200.0 * CantileverStatics(paper_rig).response(("tip_deflection", "v_oc"))
    assert tip == pytest.approx(-7.439e-3, rel=1e-4)
    assert v_oc == pytest.approx(-4.656e-3, rel=1e-4)


def test_textbook_cantilever_loads(paper_rig: RigSpec) -> None:
    # Tip force P: w(L) = P L^3 / (3 EI), w(s) = P s^2 (3L - s) / (6 EI). Uniform load q
    # (the printed coupling's inertia load, E1): w(L) = q L^4 / (8 EI). Load growing
    # linearly from the root, q0 s / L: w(L) = 11 q0 L^4 / (120 EI). Exact to rounding.
    rig = paper_rig
    ei, length, rho_a = rig.beam.bending_stiffness, rig.beam.length, rig.beam.mass_per_length
    st = CantileverStatics(rig)
    assert st.response(("tip_deflection",), "tip_force")[0] == pytest.approx(
        length**3 / (3 * ei), rel=1e-13
    )
    s = np.linspace(0.0, length, 7)
    np.testing.assert_allclose(
        st.deflection(s, "tip_force"), s**2 * (3 * length - s) / (6 * ei), rtol=1e-12, atol=1e-18
    )
    printed = CantileverStatics(rig, coupling="paper")
    assert printed.response(("tip_deflection",), "hub_acceleration")[0] == pytest.approx(
        -rho_a * length**4 / (8 * ei), rel=1e-13
    )
    assert st.response(("tip_deflection",), "hub_acceleration")[0] == pytest.approx(
        -11 * rho_a * length**5 / (120 * ei), rel=1e-13
    )


def test_hub_radius_and_tip_mass_enter_by_superposition(paper_rig: RigSpec) -> None:
    # With radius r the frame's inertia load is -rho A (r + s): r times the uniform load
    # plus the linear one; a tip mass adds -m_tip (r + L) at the tip (a tip force).
    rig = paper_rig.replace(
        hub={"radius": 0.05}, actuator={"start": 0.06}, sensor={"start": 0.06}, tip_mass=0.03
    )
    bare = rig.replace(tip_mass=0.0)
    r, length = 0.05, rig.beam.length
    names = ("tip_deflection", "v_oc")
    uniform = CantileverStatics(bare, coupling="paper").response(names, "hub_acceleration")
    at_axis = bare.replace(hub={"radius": 0.0}, actuator={"start": 0.01}, sensor={"start": 0.01})
    linear = CantileverStatics(at_axis).response(names, "hub_acceleration")  # same films
    tip_force = CantileverStatics(rig).response(names, "tip_force")
    expected = r * uniform + linear - 0.03 * (r + length) * tip_force
    np.testing.assert_allclose(
        CantileverStatics(rig).response(names, "hub_acceleration"), expected, rtol=1e-12
    )


@pytest.mark.parametrize("load", ["v_p", "hub_acceleration", "tip_force"])
def test_modal_series_converges_to_the_closed_form(paper_rig: RigSpec, load: str) -> None:
    # An independent method: the static response of N clamped-free modes, sum_i c_i g_i /
    # k_i, converges to the exact solution as N grows. Deflections converge fast (400
    # modes: 1e-6), the sensor's slope difference like 1/N (400 modes: 0.2 % for the
    # moment pair), and monotonically from 100 to 400 modes.
    exact = CantileverStatics(paper_rig).response(("tip_deflection", "v_oc"), load)
    errors = []
    for n in (100, 400):
        series = AssumedModesModel(paper_rig, n).static_response(("tip_deflection", "v_oc"), load)
        errors.append(np.abs(series / exact - 1.0))
    assert errors[1][0] < 1e-6
    assert errors[1][1] < 3e-3
    assert errors[1][1] <= errors[0][1]


def test_missing_films_give_no_response(paper_rig: RigSpec) -> None:
    # The bare-rig rule: no actuator, v_p has no effect; no sensor, v_oc reads 0 V.
    bare = CantileverStatics(paper_rig.replace(actuator=None, sensor=None))
    np.testing.assert_array_equal(bare.response(load="v_p"), [0.0, 0.0])
    assert bare.response(("v_oc",), "hub_acceleration")[0] == 0.0
    assert bare.response(("tip_deflection",), "hub_acceleration")[0] < 0.0


def test_bad_arguments(paper_rig: RigSpec) -> None:
    st = CantileverStatics(paper_rig)
    with pytest.raises(ValueError, match="load must be one of"):
        st.response(load="gravity")
    with pytest.raises(ValueError, match="outputs: 'theta' has no static response"):
        st.response(("theta",))
    with pytest.raises(TypeError, match="outputs"):
        st.response("v_oc")
    with pytest.raises(ValueError, match="coupling"):
        CantileverStatics(paper_rig, coupling="printed")
    with pytest.raises(TypeError, match="rig"):
        CantileverStatics({"beam": 1})  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"s must lie in \[0, L"):
        st.deflection(1.5)
