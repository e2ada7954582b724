"""The FEM mesh and damping helpers (no Exudyn needed)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from fem_plant.damping import bending_damping, stiffness_proportional_ratios
from fem_plant.kinematics import centre_line, hermite_basis, slope_angle_difference
from fem_plant.mesh import beam_breakpoints, beam_mesh, minimum_elements


def test_breakpoints_are_root_tip_and_film_ends(paper_rig):
    # G1: actuator 0.02..0.17 m, sensor 0.02..0.27 m, beam 0..1 m (shared start merged).
    np.testing.assert_allclose(beam_breakpoints(paper_rig), [0.0, 0.02, 0.17, 0.27, 1.0])
    assert minimum_elements(paper_rig) == 4


@pytest.mark.parametrize("n", [4, 5, 8, 16, 17, 32, 64])
def test_mesh_has_a_node_at_every_film_end_and_is_near_uniform(paper_rig, n):
    x = beam_mesh(paper_rig, n)
    assert x.shape == (n + 1,)
    assert np.all(np.diff(x) > 0)
    for p in beam_breakpoints(paper_rig):
        assert np.min(np.abs(x - p)) < 1e-12  # exact patch ends (G3, G4)
    # Minimax allocation: no segment could lose an element without its elements becoming
    # longer than the current longest element.
    breaks = beam_breakpoints(paper_rig)
    lengths = np.diff(breaks)
    counts = np.array(
        [np.sum((x[1:] > a + 1e-12) & (x[1:] <= b + 1e-12)) for a, b in itertools.pairwise(breaks)]
    )
    assert counts.sum() == n
    h_max = np.max(np.diff(x))
    for j, k in enumerate(counts):
        if k > 1:
            assert lengths[j] / (k - 1) >= h_max - 1e-12


def test_mesh_follows_hub_radius_and_rejects_too_few_elements(paper_rig):
    rig = paper_rig.replace(hub={"radius": 0.01})
    x = beam_mesh(rig, 16)
    assert x[0] == pytest.approx(0.01) and x[-1] == pytest.approx(1.01)
    with pytest.raises(ValueError, match="n_elements must be >= 4"):
        beam_mesh(paper_rig, 3)
    with pytest.raises(ValueError, match="integer"):
        beam_mesh(paper_rig, 8.0)


def test_bending_damping_gives_the_first_mode_its_ratio():
    # G7: d_b = 2 zeta_1 EI / omega_1, zeta_i = zeta_1 omega_i / omega_1.
    assert bending_damping(1.38, 0.01, 9.75) == pytest.approx(2 * 0.01 * 1.38 / 9.75)
    np.testing.assert_allclose(
        stiffness_proportional_ratios(np.array([10.0, 60.0]), 0.01), [0.01, 0.06]
    )
    with pytest.raises(ValueError):
        bending_damping(1.0, 0.01, 0.0)


def test_hermite_interpolation_reproduces_a_cubic():
    # The cable's cubic Hermite shape is exact for a cubic centre line y = x^3.
    le = 0.5
    x = np.array([0.0, le])
    pos = np.column_stack([x, x**3])
    slopes = np.column_stack([np.ones(2), 3 * x**2])
    line = centre_line(pos, slopes, np.array([le]), 10)
    np.testing.assert_allclose(line[:, 1], line[:, 0] ** 3, atol=1e-15)
    np.testing.assert_allclose(hermite_basis(np.array([0.0, 1.0]), le)[:, [0, 2]], np.eye(2))


def test_centre_line_of_many_elements_is_each_elements_hermite_curve():
    """Every element at once equals each element's own Hermite curve (hermite_basis with
    its length, element by element), bit for bit: a cubic per element over uneven
    lengths, as the mesh's nodes at the film ends make them."""
    rng = np.random.default_rng(3)
    lengths = np.array([0.02, 0.13, 0.1, 0.25, 0.5])
    pos = np.column_stack([np.concatenate([[0.0], np.cumsum(lengths)]), rng.normal(0, 0.01, 6)])
    slopes = np.column_stack([np.ones(6), rng.normal(0, 0.05, 6)])
    line = centre_line(pos, slopes, lengths, 7)
    assert line.shape == (5 * 7 + 1, 2)
    xi = np.arange(7) / 7
    for e, le in enumerate(lengths):
        w = hermite_basis(xi, le)
        own = w[:, :1] * pos[e] + w[:, 1:2] * slopes[e]
        own = own + w[:, 2:3] * pos[e + 1] + w[:, 3:4] * slopes[e + 1]
        np.testing.assert_array_equal(line[7 * e : 7 * (e + 1)], own)
    np.testing.assert_array_equal(line[-1], pos[-1])


def test_slope_angle_difference_is_rotation_invariant_and_unwrapped():
    a, b = np.array([1.0, 0.1]), np.array([1.0, -0.2])
    d = slope_angle_difference(a, b)
    assert d == pytest.approx(np.arctan(-0.2) - np.arctan(0.1))
    rot = np.array([[np.cos(3.0), -np.sin(3.0)], [np.sin(3.0), np.cos(3.0)]])  # near pi
    assert slope_angle_difference(rot @ a, rot @ b) == pytest.approx(d)
