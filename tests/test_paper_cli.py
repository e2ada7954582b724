"""``python -m studies paper``: end to end on the reduced plant and a short FEM run; errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from process_tools import read_only_folder

from studies.cli import main
from studies.trajectory import Trajectory

FIGURES = (
    "fig4_motor_step",
    "fig5_actuator_step",
    "fig6_joint_angle",
    "fig7_tip_displacement",
    "fig8_mpc_voltages",
)


def test_paper_end_to_end_on_the_reduced_plant(tmp_path) -> None:
    out = tmp_path / "paper"
    assert (
        main(["paper", "--plant", "reduced", "--duration", "1.5", "--out", str(out), "--quiet"])
        == 0
    )
    for name in FIGURES:
        assert (out / f"{name}.png").stat().st_size > 10_000
        header = (out / f"{name}.csv").read_text().splitlines()[0]
        assert header.startswith("time_s,reduced_")
    for name in ("table1.csv", "summary.md", "summary.json", "paper.rrd"):
        assert (out / name).exists(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["plants"] == ["reduced"]
    # Table I: closed form (15) and the reduced model's free-hub frequency (E1, E5).
    assert summary["table1"]["omega_clamped_closed_form"][0] == pytest.approx(9.749, abs=1e-3)
    assert summary["table1"]["omega_free_reduced_N4"][0] == pytest.approx(11.575, abs=1e-3)
    mpc = summary["metrics"]["reduced/mpc"]
    assert mpc["bound_violations"] == 0 and mpc["solver_failures"] == 0 and mpc["completed"]
    # The saved run is the one the metrics were computed from.
    run = Trajectory.load(out / "runs" / "reduced_mpc.npz")
    assert run.theta.size == 151
    assert np.max(np.abs(run.tip_deflection)) == pytest.approx(mpc["peak_tip_deflection_m"])
    text = (out / "summary.md").read_text()
    assert "| settling_time_s | s |" in text and "![fig6_joint_angle]" in text
    assert math.isfinite(summary["wall_time_s"])


def test_paper_short_fem_run(tmp_path) -> None:
    out = tmp_path / "fem"
    assert main(["paper", "--plant", "fem", "--duration", "0.3", "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    # The FEM's free-hub first frequency against the reduced model (E1: 11.575 rad/s).
    assert summary["table1"]["omega_free_fem"][0] == pytest.approx(11.575, rel=2e-3)
    assert summary["metrics"]["fem/mpc"]["completed"]
    run = Trajectory.load(out / "runs" / "fem_mpc.npz")
    assert run.beam_shapes.ndim == 3 and run.beam_shapes.shape[0] >= 10


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--config", "{tmp}/missing.toml"], "rig file not found"),
        (["--config", "{tmp}/bad.toml"], "not valid TOML"),
        (["--config", "{tmp}/unknown.toml"], "beam.colour"),
        (["--config", "{tmp}/negative.toml"], "hub.inertia"),
        (["--out", "{tmp}/file.txt"], "--out: {tmp}/file.txt is a file, not a folder"),
        (["--out", "{tmp}/file.txt/sub"], "{tmp}/file.txt is a file"),
        (["--duration", "-1"], "--duration: must be a positive time"),
        (["--duration", "1.005"], "--duration: must be a whole number of samples"),
        # 1e11 samples: the record alone would be hundreds of TB (was an ArrayMemoryError).
        (["--duration", "1e9"], "--duration: a run of 1e+09 s"),
    ],
)
def test_option_errors_exit_nonzero_without_traceback(tmp_path, capsys, args, message) -> None:
    (tmp_path / "bad.toml").write_text("[beam\n")
    (tmp_path / "unknown.toml").write_text("[beam]\ncolour = 1.0\n")
    (tmp_path / "negative.toml").write_text('base = "paper"\n[hub]\ninertia = -0.1\n')
    (tmp_path / "file.txt").write_text("x")
    argv = ["paper", "--plant", "reduced", "--quiet", "--out", str(tmp_path / "o")]
    argv += [a.format(tmp=tmp_path) for a in args]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message.format(tmp=tmp_path) in err and "Traceback" not in err
    assert err.startswith("error: ") and err.count("\n") == 1


@pytest.fixture
def read_only_dir(tmp_path):
    with read_only_folder(tmp_path) as folder:
        yield folder


def test_read_only_output_folder_is_a_one_line_error(read_only_dir, capsys) -> None:
    assert main(["paper", "--plant", "reduced", "--quiet", "--out", str(read_only_dir / "p")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: --out: cannot write in {read_only_dir}")
    assert "Read-only file system" in err or "Permission denied" in err


def test_unknown_plant_is_an_input_error(capsys) -> None:
    """One ``error:`` line naming the option and the paper's plants, exit 2."""
    assert main(["paper", "--plant", "truth"]) == 2
    err = capsys.readouterr().err
    assert "error: --plant: must be one of ['reduced', 'fem', 'both'], got 'truth'" in err


def test_module_entry_point_reports_errors_cleanly(tmp_path) -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "studies", "paper", "--config", str(tmp_path / "none.toml")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert "error: rig file not found" in proc.stderr and "Traceback" not in proc.stderr


def test_paper_progress_bar_counts_runs_and_samples(tmp_path, capsys) -> None:
    out = tmp_path / "paper"
    assert main(["paper", "--plant", "reduced", "--duration", "0.5", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    # 5 runs of 50 samples on one plant (2 open loop; MPC, PI, PD); the final state of the
    # one tqdm bar.
    assert "250/250" in err and "5 done, 0 failed" in err
    assert err.rstrip().endswith(f"results in {out}")


def test_the_paper_controllers_are_built_as_before(paper_rig) -> None:
    # studies.build against the direct construction through studies.controllers (the one
    # place where controller settings come from the rig): the same first moves.
    from reduced_model import AssumedModesModel
    from studies.controllers import make_mpc, make_pd, make_pi
    from studies.paper import PaperSetup, make_paper_controllers

    setup = PaperSetup(paper_rig)
    built = make_paper_controllers(setup)
    direct = {
        "mpc": make_mpc(paper_rig, AssumedModesModel(paper_rig, 1).discretize(0.01), p=70, m=5),
        "pi": make_pi(paper_rig, 0.01),
        "pd": make_pd(paper_rig, 0.01),
    }
    assert list(built) == ["mpc", "pi", "pd"]
    y = np.array([0.0, 0.0])
    for name in ("mpc", "pi", "pd"):
        built[name].reset()
        direct[name].reset()
        for _ in range(3):
            a = built[name].step(y, setup.reference)
            b = direct[name].step(y, setup.reference)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)


def test_paper_job_on_a_rig_with_film_mechanics(tmp_path) -> None:
    """With the films' mass and stiffness (docs/modeling.md I6) the printed coupling (E1)
    makes M indefinite: Table I keeps its column, empty, says why, and the job runs."""
    rig = tmp_path / "films.toml"
    rig.write_text('base = "paper"\nfilm_mechanics = true\n')
    out = tmp_path / "paper"
    argv = ["paper", "--plant", "reduced", "--duration", "1.0", "--config", str(rig)]
    assert main([*argv, "--out", str(out), "--quiet"]) == 0
    table = json.loads((out / "summary.json").read_text())["table1"]
    assert all(math.isnan(v) for v in table["omega_free_reduced_paper_coupling"])
    assert table["omega_free_reduced_N8"][0] > 14.0  # stiffer with the films (14.27 rad/s)
    assert "makes this rig's mass matrix indefinite" in (out / "summary.md").read_text()


# ---------------------------------------------------------------------- rigs as built (issue 20)
#: Rig files of rigs as they are built: changes to the paper's rig, each what a user writes.
RIG_FILES = {
    "bare": 'base = "paper"\nsensor = "none"\nactuator = "none"\n',
    "sensor_only": 'base = "paper"\nactuator = "none"\n',
    "actuator_only": 'base = "paper"\nsensor = "none"\n',
}


@pytest.mark.parametrize("name", list(RIG_FILES))
def test_paper_job_on_rigs_without_films(tmp_path, capsys, name) -> None:
    """It used to stop on these rigs (AttributeError on d31, then ``measurement_noise_std:
    must be > 0``, then a singular terminal steady state); summary.md names the file."""
    rig = tmp_path / f"{name}.toml"
    rig.write_text(RIG_FILES[name])
    out = tmp_path / "paper"
    argv = ["paper", "--plant", "reduced", "--duration", "1.0", "--config", str(rig)]
    assert main([*argv, "--out", str(out), "--quiet"]) == 0
    assert "Traceback" not in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["errors"] == {} and summary["rig_file"] == str(rig)
    assert all(m["completed"] for m in summary["metrics"].values())
    assert f"Rig: the rig file `{rig}`" in (out / "summary.md").read_text()
    # Figs. 4-5's lower panel: the sensor's voltage, or without a sensor film (which would
    # read a flat 0 V) the tip deflection it would have seen.
    header = (out / "fig4_motor_step.csv").read_text().splitlines()[0]
    shown = "v_oc_V" if name == "sensor_only" else "tip_deflection_m"
    assert header == f"time_s,reduced_theta_rad,reduced_{shown}"


def test_paper_job_on_a_film_less_rig_on_the_fem(tmp_path) -> None:
    rig = tmp_path / "bare.toml"
    rig.write_text(RIG_FILES["bare"])
    out = tmp_path / "paper"
    argv = ["paper", "--plant", "fem", "--duration", "0.3", "--config", str(rig), "--quiet"]
    assert main([*argv, "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["errors"] == {} and summary["plants"] == ["fem"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        # A partial file without base no longer takes the paper's rig silently.
        ("[hub]\nfriction = 0.5\n", "error: beam: missing from the rig file"),
        ("[beam]\nlength = 0.5\n", "error: beam.density: missing from the rig file"),
    ],
)
def test_rigs_the_paper_job_refuses_are_one_line_errors(tmp_path, capsys, text, message) -> None:
    rig = tmp_path / "rig.toml"
    rig.write_text(text)
    out = tmp_path / "paper"
    assert main(["paper", "--plant", "reduced", "--config", str(rig), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


FRICTIONLESS = 'base = "paper"\n[hub]\nfriction = 0.0\n'


def test_the_paper_job_compares_the_mpc_with_the_pi_and_the_pd(tmp_path) -> None:
    """Issue 21 item 3: the PD baseline beside the paper's PI; on a rig without viscous
    friction (the PI's symmetric optimum needs B_m > 0) the default leaves the PI out and
    says why, where the job used to refuse the rig."""
    out = tmp_path / "paper"
    argv = ["paper", "--plant", "reduced", "--duration", "3", "--quiet"]
    assert main([*argv, "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["setup"]["controllers"] == ["mpc", "pi", "pd"]
    assert sorted(summary["metrics"]) == ["reduced/mpc", "reduced/pd", "reduced/pi"]
    pd = summary["metrics"]["reduced/pd"]
    # The PD's rule (critically damped at a third of the first clamped mode) settles the
    # paper's move without the PI's 35 % overshoot (docs/controller.md: 1.80 s, 0.008 %).
    assert pd["overshoot_percent"] < 0.1 and pd["settling_time_s"] == pytest.approx(1.80, abs=0.05)
    text = summary["paragraphs"]["fig7_tip_displacement"]
    assert "the PI's peak tip deflection" in text and "the PD's peak tip deflection" in text
    from studies.paper import _comparison_title  # Figs. 6-7's title

    assert _comparison_title(("mpc", "pi", "pd")) == "MPC (line) vs PI (dashed), PD (dotted)"
    assert "compared with the PI and the PD" in (out / "summary.md").read_text()
    header = (out / "fig6_joint_angle.csv").read_text().splitlines()[0]
    assert "reduced_pd_theta" in header

    rig = tmp_path / "frictionless.toml"
    rig.write_text(FRICTIONLESS)
    bare = tmp_path / "bare"
    argv = ["paper", "--plant", "reduced", "--duration", "3", "--config", str(rig), "--quiet"]
    assert main([*argv, "--out", str(bare)]) == 0
    summary = json.loads((bare / "summary.json").read_text())
    assert summary["setup"]["controllers"] == ["mpc", "pd"]
    assert "viscous friction" in summary["left_out"]["pi"]
    assert "No PI run: the rig has no viscous friction" in summary["paragraphs"]["fig6_joint_angle"]
    assert summary["metrics"]["reduced/pd"]["overshoot_percent"] < 0.1


@pytest.mark.parametrize(
    ("args", "message"),
    [
        # An explicit PI on a rig without viscous friction: the PI's own error, up front.
        (["--config", "{rig}", "--baselines", "pi"], "error: hub.friction: the PI baseline's"),
        (["--baselines", "pi,lqr"], "error: --baselines: must be a list of distinct names"),
        (["--baselines", "pd,pd"], "error: --baselines: must be a list of distinct names"),
    ],
)
def test_baselines_the_paper_job_refuses(tmp_path, capsys, args, message) -> None:
    rig = tmp_path / "frictionless.toml"
    rig.write_text(FRICTIONLESS)
    out = tmp_path / "paper"
    argv = ["paper", "--plant", "reduced", "--out", str(out), *(a.format(rig=rig) for a in args)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_the_paper_job_on_a_rig_of_ones_own_says_what_it_applied(tmp_path) -> None:
    """Issue 20 item 7: the set point, sample time, horizons and tuning are options; the
    open-loop steps are the paper's fractions of this rig's limits, a step beyond a limit
    is captioned as clipped (it said 40 V where every sample was 10 V); Table I prints the
    paper's printed values only beside the paper's beam."""
    rig = tmp_path / "rig.toml"
    rig.write_text(
        'base = "paper"\n[amplifier]\nmotor_voltage_min = -10.0\nmotor_voltage_max = 10.0\n'
        "[beam]\nlength = 0.8\n"
    )
    out = tmp_path / "own"
    args = ["paper", "--config", str(rig), "--plant", "reduced", "--duration", "0.5"]
    args += ["--set-point", "30", "--tuning", "robust", "--horizon", "60", "--out", str(out)]
    assert main([*args, "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    setup = summary["setup"]
    assert (setup["set_point_deg"], setup["p"], setup["tuning"]) == (30.0, 60, "robust")
    assert setup["open_loop_steps"]["open_loop_motor"] == [8.0, 0.0]  # 80 % of 10 V
    assert summary["paragraphs"]["fig4_motor_step"].startswith("Open loop, 8 V motor step.")
    assert "omega_clamped_paper" not in summary["table1"]
    assert "lambda_L_paper" not in (out / "table1.csv").read_text()
    assert "the paper's printed values are for its own beam" in summary["paragraphs"]["table1"]
    assert "MPC tuning 'robust'" in (out / "summary.md").read_text()

    clipped = tmp_path / "clipped"
    assert main([*args[:7], "--motor-step", "40", "--out", str(clipped), "--quiet"]) == 0
    text = json.loads((clipped / "summary.json").read_text())["paragraphs"]["fig4_motor_step"]
    assert text.startswith(
        "Open loop, 10 V motor step (40 V requested, clipped to the amplifier's limit)."
    )


def test_the_paper_rig_keeps_its_steps_and_printed_table(tmp_path) -> None:
    from fem_plant.rig import RigSpec
    from studies.paper import PaperSetup

    setup = PaperSetup(RigSpec.paper())
    assert setup.open_loop_steps == {
        "open_loop_motor": (40.0, 0.0),
        "open_loop_actuator": (0.0, 200.0),
    }
    out = tmp_path / "paper"
    args = ["paper", "--plant", "reduced", "--duration", "0.3", "--out", str(out), "--quiet"]
    assert main(args) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["table1"]["omega_clamped_paper"][0] == 9.7474
    assert summary["paragraphs"]["fig4_motor_step"].startswith("Open loop, 40 V motor step.")
    assert summary["paragraphs"]["fig5_actuator_step"].startswith(
        "Open loop, 200 V actuator step."
    )


def test_a_long_line_is_plotted_as_its_envelope():
    """A figure is 840 pixels wide: an hour of samples (360,001) is drawn as at most
    ``_PLOT_POINTS`` points that keep every bucket's extremes (here a 1 s ripple on a slow
    drift, and one spike), in time order; a run shorter than 100 s is drawn as it is."""
    from studies.paper import _PLOT_POINTS, _thinned

    t = np.arange(360_001) * 0.01
    y = 1e-3 * t + np.sin(2 * np.pi * t)
    y[123_457] = 50.0
    t_drawn, y_drawn = _thinned(t, y)
    assert len(t_drawn) <= _PLOT_POINTS + 100 and np.all(np.diff(t_drawn) >= 0)
    assert y_drawn.max() == 50.0 and y_drawn.min() == y.min()
    assert t_drawn[-1] == t[-1]  # to the end of the run
    short = t[:_PLOT_POINTS]
    assert _thinned(short, y[:_PLOT_POINTS])[0] is short
