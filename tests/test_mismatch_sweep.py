"""One-factor-at-a-time sweeps of a study, the new Monte Carlo distributions, and the
sweep part of the report (docs/studies.md, "Sweeps").

References: the case count and composition by construction (nominal + grid x (base,
sweep levels, draws)); the distributions by their exact moments (a log-uniform's log is
uniform: mean and standard deviation known; a choice is uniform over its values), checked
to 4 standard errors of the sample; the report's thresholds on a table whose metrics are
given by hand, so every verdict is known.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pandas as pd
import pytest

from fem_plant.errors import InputError
from studies.mismatch import load_results, run_study, study_from_dict
from studies.mismatch.report import write_report
from studies.mismatch.report.sweeps import first_levels, sweep_headline, sweep_table
from studies.mismatch.spec import _draw

DELAY = "loop.delay"
FRICTION = "truth.hub.coulomb_friction"
BITS = "loop.v_theta_bits"


def _study(**extra):
    data = {"name": "sweep", "plant": "reduced", "manoeuvre": {"duration": 1.5}, **extra}
    return study_from_dict(data)


SMALL = {
    "grid": {"controller.kind": ["mpc", "pi"]},
    "sweep": {
        DELAY: [0.0, 0.005, 0.01, 0.005],  # the base level and a repeat are merged
        "stiction": [{FRICTION: 0.1, "truth.hub.breakaway_torque": 0.2}],
    },
    "monte_carlo": {
        "n_cases": 3,
        "seed": 5,
        "distributions": {
            DELAY: {"kind": "uniform", "low": 0.0, "high": 0.01},
            BITS: {"kind": "choice", "values": [16, 12]},
        },
    },
}


def test_cases_are_grid_times_base_sweep_levels_and_draws() -> None:
    spec = _study(**SMALL)
    assert spec.sweep[DELAY] == [{DELAY: 0.005}, {DELAY: 0.01}]
    assert any("base level" in n for n in spec.notes) and any("repeats" in n for n in spec.notes)
    cases = spec.cases()
    # 2 grid points x (1 base + 3 sweep levels + 3 draws) + the nominal, which is the MPC's
    # base: 14 distinct cases.
    assert spec.n_cases == len(cases) == 14 == len({c.case_id for c in cases})
    parts = [(c.part, c.sweep_key) for c in cases]
    assert parts.count(("grid", None)) == 2  # the nominal (MPC base) and the PI base
    assert parts.count(("sweep", DELAY)) == 4 and parts.count(("sweep", "stiction")) == 2
    assert sum(p == "monte_carlo" for p, _ in parts) == 6
    for case in cases:
        if case.part == "sweep":  # one axis varied alone, every other key at the base
            changed = {k for k in case.variation if k != "controller.kind"}
            assert changed == set(spec.sweep[case.sweep_key][0])
            assert case.config["loop"]["v_theta_bits"] == 0
    stiction = next(c for c in cases if c.sweep_key == "stiction")
    assert stiction.config["truth"]["hub"]["breakaway_torque"] == 0.2
    assert stiction.config["loop"]["delay"] == 0.0


def test_without_a_sweep_the_earlier_composition_holds() -> None:
    """grid x draws + the nominal (no base per grid point), as before sweeps existed."""
    mc = SMALL["monte_carlo"]
    spec = _study(grid=SMALL["grid"], monte_carlo=mc)
    assert spec.n_cases == len(spec.cases()) == 1 + 2 * 3


@pytest.mark.parametrize(
    ("sweep", "match"),
    [
        ({"loop.jitter": [0.001]}, r"sweep\.loop\.jitter: not a configuration key"),
        ({DELAY: [0.005, 0.02]}, r"sweep\.loop\.delay\[1\] = 0\.02: loop\.delay: must be in"),
        ({DELAY: []}, r"sweep\.loop\.delay: must be a non-empty list"),
        ({DELAY: 0.005}, r"sweep\.loop\.delay: must be a non-empty list"),
        ({BITS: [12, 40]}, r"sweep\.loop\.v_theta_bits\[1\] = 40: loop\.v_theta_bits"),
        ({"controller.kind": ["pi"]}, r"sweep\.controller\.kind: .* also varied in \[grid\]"),
        ({"axis": [{"truth.hub.nope": 1.0}]}, r"truth\.hub\.nope"),
        ({"axis": [{}]}, r"sweep\.axis\[0\] = \{\}: a level must set at least one key"),
        ({"truth.film_mechanics": ["yes"]}, r"sweep\.truth\.film_mechanics\[0\] = 'yes'"),
    ],
)
def test_bad_sweeps_name_the_key_and_value(sweep, match) -> None:
    with pytest.raises(InputError, match=match):
        _study(grid={"controller.kind": ["mpc", "pi"]}, sweep=sweep)


def test_a_sweep_counts_towards_max_cases() -> None:
    with pytest.raises(InputError, match=r"has 2,001 cases"):
        study_from_dict(
            {"name": "x", "plant": "reduced", "sweep": {DELAY: [i * 1e-6 for i in range(1, 2001)]}},
            max_cases=2000,
        )


def test_log_uniform_and_choice_draw_their_distributions() -> None:
    """log_uniform on [1e-4, 1e-2]: log10 of the draws uniform on [-4, -2] (mean -3, std
    2 / sqrt(12)); choice: each value with probability 1/3. 4 standard errors."""
    rng = np.random.default_rng(0)
    n = 20_000
    spec = {"kind": "log_uniform", "low": 1e-4, "high": 1e-2}
    logs = np.log10([_draw(rng, spec) for _ in range(n)])
    assert logs.min() >= -4.0 and logs.max() <= -2.0
    std = 2.0 / math.sqrt(12.0)
    assert abs(logs.mean() + 3.0) < 4 * std / math.sqrt(n)
    assert abs(logs.std() - std) < 0.01 * std
    values = [_draw(rng, {"kind": "choice", "values": [False, True, 7]}) for _ in range(n)]
    for value in (False, True, 7):
        count = sum(v is value if isinstance(value, bool) else v == value and v is not True
                    for v in values)  # fmt: skip
        p = 1.0 / 3.0
        assert abs(count / n - p) < 4 * math.sqrt(p * (1 - p) / n), value


@pytest.mark.parametrize(
    ("key", "dist", "match"),
    [
        (DELAY, {"kind": "log_uniform", "low": 0.0, "high": 1.0}, r"\.low: must be > 0"),
        (DELAY, {"kind": "log_uniform", "low": 1.0, "high": 0.5}, "low must be below high"),
        (BITS, {"kind": "choice", "values": [16]}, r"\.values: must be a list of 2 or more"),
        (BITS, {"kind": "choice", "values": 16}, r"\.values: must be a list of 2 or more"),
        (DELAY, {"kind": "choice", "values": [0.001, 1e-3]}, r"2 or more distinct values"),
        (BITS, {"kind": "choice", "values": [16, 99]}, r"values\[1\] = 99: loop\.v_theta_bits"),
        (BITS, {"kind": "normal", "std": 1.0}, r"only real-valued keys .* \(use kind = 'choice'"),
        (BITS, {"kind": "beta"}, r"kind one of \['choice', 'log_uniform', 'normal', 'uniform'\]"),
        (DELAY, {"kind": "log_uniform", "low": 1e-3, "high": 0.05}, r"draws reach .*loop\.delay"),
    ],
)
def test_bad_distributions_name_the_key(key, dist, match) -> None:
    with pytest.raises(InputError, match=rf"monte_carlo\.distributions\.{key}") as err:
        _study(monte_carlo={"n_cases": 20, "seed": 0, "distributions": {key: dist}})
    assert re.search(match, str(err.value)), str(err.value)


def test_a_choice_of_flags_on_the_truth() -> None:
    spec = _study(
        monte_carlo={
            "n_cases": 8,
            "seed": 1,
            "distributions": {"truth.film_mechanics": {"kind": "choice", "values": [False, True]}},
        }
    )
    # Draws of the base's value (False) are the nominal, repeats of True one case: the
    # count from the axes knows it (2 distinct cases).
    drawn = [c.config["truth"]["film_mechanics"] for c in spec.cases()]
    assert drawn == [False, True] and spec.n_cases == 2


def test_repeated_draws_are_counted_once() -> None:
    """A choice-only Monte Carlo repeats cases: the base, a sweep level, an earlier draw;
    the count from the axes equals the distinct cases, with and without a grid/sweep."""
    choice = {BITS: {"kind": "choice", "values": [0, 12, 16]}}
    for extra in (
        {},
        {"grid": {"controller.kind": ["mpc", "pi"]}},
        {"sweep": {BITS: [12]}},
        {"grid": {"controller.kind": ["mpc", "pi"]}, "sweep": {BITS: [12, 10]}},
    ):
        spec = _study(monte_carlo={"n_cases": 9, "seed": 2, "distributions": choice}, **extra)
        cases = spec.cases()
        assert spec.n_cases == len(cases) == len({c.case_id for c in cases}), extra


# ------------------------------------------------------------------ the results table
@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    spec = _study(**SMALL)
    out = tmp_path_factory.mktemp("sweep") / spec.name
    run_study(spec, out, workers=1, progress=False)
    return spec, out


def test_the_table_says_which_axis_a_case_belongs_to(folder) -> None:
    spec, out = folder
    table = load_results(out)
    assert len(table) == spec.n_cases
    expected = {c.case_id: (c.part, c.sweep_key) for c in spec.cases()}
    for row in table.itertuples():
        part, axis = expected[row.case_id]
        assert row.part == part
        assert (pd.isna(row.sweep_key) and axis is None) or row.sweep_key == axis
    cols = list(table.columns)
    assert cols[-4:] == ["wall_time_s", "trajectory", "model_version", "evaluation"]
    assert cols.index("part") + 1 == cols.index("sweep_key")
    # The delay sweep is readable by its own column.
    delays = table[table.sweep_key == DELAY].groupby("controller.kind")[DELAY].apply(sorted)
    assert delays.to_dict() == {"mpc": [0.005, 0.01], "pi": [0.005, 0.01]}


def test_the_report_has_the_sweep_sections(folder, monkeypatch) -> None:
    _, out = folder
    import studies.mismatch.report.figures as figures

    titles: list[str] = []
    draw = figures.runs_figure

    def runs_figure(runs, path, by):
        titles.append(by)
        draw(runs, path, by)

    monkeypatch.setattr(figures, "runs_figure", runs_figure)
    report = write_report(out, recording=False).read_text()
    # best and worst chosen by the residual oscillation, and the figure says so
    assert "the smallest and the largest residual oscillation" in report
    assert titles == ["residual oscillation"]
    for section in ("## Headline", "## One imperfection at a time",
                    "### First degrading and failing levels", "## All together: Monte Carlo",
                    "## Cases"):  # fmt: skip
        assert section in report, section
    rows = pd.read_csv(out / "sweeps.csv")
    # Per axis and controller: the base level and each sweep level.
    assert len(rows) == 2 * (1 + 2) + 2 * (1 + 1)
    assert set(rows.group) == {"MPC", "PI"}
    for axis in ("loop_delay", "stiction"):
        assert (out / "figures" / f"sweep_{axis}.png").stat().st_size > 10_000
    assert "MPC:" in report and "PI:" in report
    # The residual oscillation is the tip's RMS about its mean over the last second of the
    # saved trajectory; without a static deflection (no gravity) it is the residual
    # vibration less the mean's share: sqrt(rv^2 - mean^2) <= rv (to round-off).
    table = load_results(out).set_index("case_id")
    for row in rows.itertuples():
        rv = table.loc[row.case_id, "residual_vibration_m"]
        assert 0.0 <= row.residual_oscillation_m <= rv * (1 + 1e-12)
    assert "without one" not in report  # every trajectory was there


def test_a_level_is_matched_on_every_key_of_its_axis() -> None:
    """Two levels of a named axis that share a key (truth.film_mechanics = true) and differ
    in another (predictor.film_mechanics, absent from the first: the base's false) are two
    rows, each with its own case."""
    key_t, key_p = "truth.film_mechanics", "predictor.film_mechanics"
    study = {
        "base": {"truth": {"film_mechanics": False}, "predictor": {"film_mechanics": False}},
        "grid": {},
        "sweep": {"films": [{key_t: True}, {key_t: True, key_p: True}]},
    }
    table = pd.DataFrame(
        [
            {"case_id": "base", "part": "grid", "sweep_key": None, key_t: False, key_p: False},
            {"case_id": "knows", "part": "sweep", "sweep_key": "films", key_t: True, key_p: True},
            {"case_id": "blind", "part": "sweep", "sweep_key": "films", key_t: True, key_p: False},
        ]
    ).assign(status="ok", reason="", settling_time_s=1.0, peak_tip_deflection_m=0.05,
             residual_oscillation_m=1e-6)  # fmt: skip
    rows = sweep_table(table, study, "films")
    assert list(rows.case_id) == ["base", "blind", "knows"]
    assert list(rows.level)[1:] == [f"{key_p}=False", f"{key_p}=True"]


# ------------------------------------------------------------------ thresholds
def _table(levels: list[tuple[str, float, float, float, str, str]]) -> pd.DataFrame:
    """A results table of one axis ``loop.delay`` for one controller: rows of (status,
    settling, peak tip, residual, reason, delay label) with the base first."""
    rows = []
    for i, (status, settle, peak, residual, reason) in enumerate(levels):
        rows.append({
            "case_id": f"c{i}", "status": status, "reason": reason,
            "part": "grid" if i == 0 else "sweep", "sweep_key": None if i == 0 else DELAY,
            DELAY: 0.001 * i, "settling_time_s": settle, "peak_tip_deflection_m": peak,
            "residual_oscillation_m": residual,
        })  # fmt: skip
    return pd.DataFrame(rows)


def test_thresholds_and_first_levels() -> None:
    """Settling +10 %, peak tip +10 %, residual oscillation x2 above a 0.1 mm floor; a
    limit cycle fails (and degrades every metric)."""
    study = {
        "base": {"loop": {"delay": 0.0}},
        "grid": {},
        "sweep": {DELAY: [{DELAY: 0.001 * i} for i in range(1, 6)]},
    }
    table = _table(
        [
            ("ok", 1.0, 0.050, 1e-8, ""),  # base
            ("ok", 1.09, 0.0549, 9e-5, ""),  # below every threshold (floor: 0.1 mm)
            ("ok", 1.11, 0.0549, 1.5e-4, ""),  # settling +11 %; residual above the floor
            ("ok", 1.0, 0.0551, 1.5e-4, ""),  # peak +10.2 %
            ("ok", math.nan, 0.05, 1e-8, ""),  # never settled: fails
            ("unstable", 2.0, 0.3, 0.05, "sustained oscillation (limit cycle): ..."),
        ]
    )
    rows = sweep_table(table, study, DELAY)
    assert list(rows.outcome) == ["ok", "ok", "ok", "ok", "not settled", "limit cycle"]
    assert list(rows.settling_time_s_degraded) == [False, False, True, False, True, True]
    assert list(rows.peak_tip_deflection_m_degraded) == [False, False, False, True, True, True]
    assert list(rows.residual_oscillation_m_degraded) == [False, False, True, True, True, True]
    first = first_levels(rows).iloc[0]
    assert first.settling_time_s_first == "0.002" and first.settling_time_s_position == 2
    assert first.peak_tip_deflection_m_first == "0.003"
    assert first.residual_oscillation_m_first == "0.002"
    assert first.first_failing == "0.004" and first.first_failing_class == "not settled"
    headline = "\n".join(sweep_headline(first_levels(rows), {DELAY: "delay"}))
    assert "delay at 0.002 (level 2 of 5" in headline
    assert "fails** first on: delay at 0.004 (not settled)" in headline
