"""Kinds through their registry entry alone: a controller added by one module runs from a
study file, and the report, the table and the recording name it from its entry.

References: the LQR kind (studies/kinds/lqr.py) is one module; nothing else in the project
names it, so every name a report prints for it must come from its entry. And a kind of the
user's own (a module outside the project, named in a study file's ``imports``) runs the
same way, in worker processes too, as does a metric of the user's own.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest

from fem_plant.errors import InputError
from studies import Trajectory
from studies.metrics import METRICS
from studies.mismatch import load_results, load_study, run_study
from studies.mismatch.report import write_report
from studies.recording._runs import RunInfo
from studies.registry import CONTROLLERS

ROOT = Path(__file__).resolve().parents[1]


def test_only_its_own_module_names_the_lqr_kind() -> None:
    """A kind is its module and its entry: no other source file of the project names it."""
    found = subprocess.run(
        ["grep", "-rlw", "--include=*.py", "lqr", "fem_plant", "reduced_model", "mpc", "studies"],
        cwd=ROOT, capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert found.stdout.split() == ["studies/kinds/lqr.py"]


def test_an_lqr_runs_from_a_study_file_and_the_report_names_it(tmp_path) -> None:
    study = tmp_path / "kinds.toml"
    study.write_text(
        'name = "kinds"\nplant = "reduced"\n[manoeuvre]\nduration = 3.0\n'
        '[grid]\n"controller.kind" = ["mpc", "lqr", "pi"]\n'
    )
    spec = load_study(study)
    out = tmp_path / "kinds"
    results = run_study(spec, out, workers=2, progress=False)
    assert results.counts["failed"] == 0 and results.saved == 3
    table = load_results(out)
    assert set(table["controller.kind"]) == {"mpc", "lqr", "pi"}
    lqr = table[table["controller.kind"] == "lqr"].iloc[0]
    assert lqr["qp_time_median_us"] != lqr["qp_time_median_us"]  # NaN: it solves no QP
    write_report(out, recording=False)
    text = (out / "report.md").read_text()
    entry = CONTROLLERS["lqr"]
    assert "| lqr |" in text  # the varied value, in the case table
    # The legend and colour of a recorded LQR run come from its entry.
    info = RunInfo("reduced/lqr", 0)
    assert info.label == entry.label and info.colour != RunInfo("reduced/mpc", 0).colour


def test_a_report_setup_line_names_the_base_controller_from_its_entry(tmp_path) -> None:
    study = tmp_path / "lqr.toml"
    study.write_text(
        'name = "lqr"\nplant = "reduced"\n[controller]\nkind = "lqr"\n'
        '[manoeuvre]\nduration = 3.0\n[grid]\n"predictor.errors.hub_inertia" = [0.0, 0.3]\n'
    )
    out = tmp_path / "lqr"
    run_study(load_study(study), out, workers=1, progress=False)
    write_report(out, recording=False)
    text = (out / "report.md").read_text()
    entry = CONTROLLERS["lqr"]
    assert f"- Controller: {entry.title}, Ts = 0.01 s" in text
    assert f"the 1-mode {entry.noun} (exact coupling, modal damping)" in text
    assert "PI (symmetric optimum)" not in text and "MPC" not in text.split("## Findings")[1][:400]


USER_KIND = '''
"""A user's controller kind: a proportional hub controller, registered on import."""
from dataclasses import dataclass, field

import numpy as np

from mpc.validation import check_real
from studies.registry import ControllerKind, register_controller
from studies.settings import Settings, param


@dataclass(frozen=True)
class PSettings(Settings):
    gain: float = field(default=40.0, metadata=param("proportional gain", "V/V"))

    def __post_init__(self):
        object.__setattr__(self, "gain", check_real("gain", self.gain))


class PController:
    def __init__(self, gain, Ts):
        self.gain, self.Ts = gain, Ts

    def reset(self, u0=None):
        pass

    def step(self, y, r):
        return np.array([np.clip(self.gain * (r[0] - y[0]), -50.0, 50.0), 0.0])


def build(context):
    return PController(context.settings.gain, context.Ts)


register_controller(ControllerKind(
    name="user_p", label="P", title="P (the user's)", noun="P controller",
    settings=PSettings, build=build, uses_model=False,
))
'''


def test_a_kind_of_ones_own_runs_from_a_study_file(tmp_path, monkeypatch) -> None:
    """A module outside the project, named in the study's ``imports``, registers a kind;
    its settings are study keys (checked, labelled); it runs in worker processes too."""
    (tmp_path / "user_kind.py").write_text(USER_KIND)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))  # for the spawned workers
    study = tmp_path / "mine.toml"
    study.write_text(
        'name = "mine"\nimports = ["user_kind"]\nplant = "reduced"\n'
        '[controller]\nkind = "user_p"\n[manoeuvre]\nduration = 3.0\n'
        '[grid]\n"controller.gain" = [20.0, 40.0]\n'
    )
    try:
        spec = load_study(study)
        out = tmp_path / "mine"
        results = run_study(spec, out, workers=2, progress=False)
        assert results.saved == 2 and results.counts["failed"] == 0  # 40 is the base's
        table = load_results(out)
        assert sorted(table["controller.gain"]) == [20.0, 40.0]
        write_report(out, recording=False)
        text = (out / "report.md").read_text()
        assert "- Controller: P (the user's), Ts = 0.01 s" in text
        assert "proportional gain (V/V)" in text  # the varied key's label, from its field
        bad = tmp_path / "bad.toml"
        bad.write_text(study.read_text().replace("[20.0, 40.0]", '["x"]'))
        with pytest.raises(InputError, match=r"controller\.gain: must be a real number"):
            load_study(bad)
    finally:
        CONTROLLERS.remove("user_p")


USER_METRIC = '''
"""A user's metric, registered on import: the hub's error at the end of the run."""
from studies.metrics import metric


@metric("final_hub_error_rad", "rad", "final hub error")
def final_hub_error(c):
    return float(c.traj.theta[-1] - c.set_point)
'''


def test_a_metric_of_ones_own_is_computed_tabled_and_reported(tmp_path, monkeypatch) -> None:
    """A module named in ``imports`` registers a metric: every case gets it (evaluated in
    the writing process, from the trajectory), the table has its column, the report shows
    it with its label and unit; the value is the trajectory's (an independent reading)."""
    (tmp_path / "user_metric.py").write_text(USER_METRIC)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path))
    study = tmp_path / "mine.toml"
    study.write_text(
        'name = "metric"\nimports = ["user_metric"]\nplant = "reduced"\n'
        '[manoeuvre]\nduration = 1.0\n[grid]\n"predictor.errors.hub_inertia" = [0.3]\n'
        '[report]\nmetrics = ["final_hub_error_rad", "settling_time_s"]\n'
    )
    try:
        out = tmp_path / "metric"
        run_study(load_study(study), out, workers=2, progress=False)
        table = load_results(out)
        assert table["final_hub_error_rad"].notna().all() and len(table) == 2
        for _, row in table.iterrows():
            traj = Trajectory.load(out / row["trajectory"])
            theta_ref = np.radians(row["manoeuvre.set_point_deg"])
            assert row["final_hub_error_rad"] == float(traj.theta[-1] - theta_ref)
        write_report(out, recording=False)
        assert "final hub error (rad)" in (out / "report.md").read_text()
    finally:
        METRICS.remove("final_hub_error_rad")


def test_an_unknown_import_is_named() -> None:
    from studies.mismatch import study_from_dict

    with pytest.raises(InputError, match=r"^imports: cannot import 'no_such_module'"):
        study_from_dict({"name": "x", "imports": ["no_such_module"]})
