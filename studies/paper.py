"""The main job: reproduce the paper (Table I, Figs. 4 to 8) on the reduced process and the FEM.

``run_paper(PaperSetup(rig), out_dir)`` runs every simulation the paper shows, on the paper's
own 4-mode process model (as the paper did) and on the finite-element truth, and writes:
``table1.csv``, ``fig4_motor_step`` ... ``fig8_mpc_voltages`` (``.png`` and ``.csv``),
``summary.md``, ``summary.json``, ``paper.rrd`` and every run as ``runs/<plant>_<run>.npz``.
"""

from __future__ import annotations

import json
import math
import signal as _signal
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fem_plant.errors import InputError
from fem_plant.rig import RigSpec
from mpc.validation import check_real, check_time
from reduced_model import AssumedModesModel, SteppedBeam, clamped_free_roots
from studies.beam_drawing import with_beam_shape
from studies.build import build_controller, build_plant, build_run, simulate_run
from studies.harness import Controller, OpenLoop, simulate
from studies.metrics import metric_units, positioning_metrics
from studies.outdir import prepare_folder
from studies.plant import Plant
from studies.progress import Progress
from studies.run import RunSpec, check_memory
from studies.trajectory import Trajectory

__all__ = [
    "PAPER_BASELINES",
    "PAPER_CONTROLLERS",
    "PAPER_PLANTS",
    "PaperInterrupted",
    "PaperSetup",
    "make_paper_controllers",
    "make_plant",
    "run_paper",
]

#: The paper's plants: its own reduced 'process' model and, beside it, the FEM truth.
PAPER_PLANTS = ("reduced", "fem")
#: The baselines the MPC is compared with (Figs. 6-7), in order: the paper's PI and the PD
#: on the hub angle that needs no viscous friction (issue 21 item 3, docs/controller.md).
PAPER_BASELINES = ("pi", "pd")
#: Every controller the paper job can run: the MPC (Fig. 8 shows its voltages) and the
#: baselines. A setup runs the MPC and ``PaperSetup.baselines`` of these.
PAPER_CONTROLLERS = ("mpc", *PAPER_BASELINES)
_MPC = PAPER_CONTROLLERS[0]
#: How the figures draw each controller (the paper: MPC line, PI dashed; the PD dotted).
_DASH = {"mpc": "-", "pi": "--", "pd": ":"}
#: A run key of the setup's fields: its errors name the setup's field, not the run's key.
_SETUP_FIELDS = {
    "controller.Ts": "Ts",
    "controller.p": "p",
    "controller.m": "m",
    "manoeuvre.set_point_deg": "set_point_deg",
    "controller.tuning": "tuning",
    "tuning": "tuning",
    "manoeuvre.duration": "closed_loop_duration",
    "process_modes": "process_modes",
    "predictor.n_modes": "predictor_modes",
    "fem_elements": "fem_elements",
}

#: The paper's open-loop steps as fractions of its amplifiers' upper limits (Figs. 4 and 5:
#: 40 V of the motor's 50 V, 200 V of the actuator's 200 V): on another rig, the same
#: fractions of its own limits.
OPEN_LOOP_STEP_FRACTIONS = {"v_m": 0.8, "v_p": 1.0}

# Table I of the paper as printed (lambda_i L and omega_i in rad/s).
TABLE_I_PRINTED = {
    "lambda_L": (1.8751, 4.6940, 7.8547, 10.9955),
    "omega": (9.7474, 61.0838, 171.0406, 335.1738),
}


@dataclass(frozen=True)
class PaperSetup:
    """Everything the paper's simulations depend on, with the paper's values as defaults.

    Attributes
    ----------
    rig : RigSpec
        The rig (default :meth:`RigSpec.paper`).
    Ts : float
        Controller sample time, s (G5: 0.01).
    set_point_deg : float
        Positioning set point, degrees (the paper: 57; G8).
    process_modes : int
        Modes of the reduced 'process' model (the paper: 4).
    predictor_modes : int, optional
        Modes of the MPC's predictor; None: the design rule's
        (``studies.mpc_design.predictor_modes``: 1 on the paper's rig at Ts = 10 ms).
    p : int, optional
        Prediction horizon; None: derived by G5's rule (``studies.mpc_design``; 70 on the
        paper's rig).
    m : int
        Control horizon (the paper: 5).
    tuning : str, optional
        The MPC's tuning (``studies.controllers.TUNINGS``; None: ``make_mpc``'s default).
    closed_loop_duration : float
        Length of the positioning runs (Figs. 6 to 8), s.
    motor_step_voltage, actuator_step_voltage : float, optional
        Open-loop step sizes (Figs. 4 and 5), V. None: the paper's steps as fractions of
        its amplifier limits, on this rig's limits (:data:`OPEN_LOOP_STEP_FRACTIONS`: the
        paper's 40 V of +-50 V and 200 V of +-200 V); a step beyond the rig's limit is
        clipped by its amplifier, and the figure says so.
    open_loop_duration : float
        Length of the open-loop runs, s.
    fem_elements : int or None
        Elements of the FEM beam; None takes the plant's default mesh.
    shape_interval : float
        How often beam shapes are recorded for the Rerun recording, s.
    baselines : tuple of str, optional
        The controllers the MPC is compared with, of :data:`PAPER_BASELINES` (``()``: the
        MPC alone). None: both, the paper's PI and the PD, except the PI on a rig without
        viscous friction (``hub.friction = 0``), which the PI's symmetric optimum cannot be
        designed for (:func:`studies.controllers.make_pi`); :attr:`left_out` says why.
    """

    rig: RigSpec
    Ts: float = 0.01
    set_point_deg: float = 57.0
    process_modes: int = 4
    predictor_modes: int | None = None
    p: int | None = None
    m: int = 5
    tuning: str | None = None
    closed_loop_duration: float = 5.0
    motor_step_voltage: float | None = None
    actuator_step_voltage: float | None = None
    open_loop_duration: float = 2.0
    fem_elements: int | None = None
    shape_interval: float = 0.02
    baselines: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.rig, RigSpec):
            raise InputError(f"rig: must be a RigSpec, got {type(self.rig).__name__}")
        object.__setattr__(self, "baselines", _check_baselines(self.baselines))
        # What is not a run's (the open-loop tests, the recording's frames) is checked here;
        # the rest by the runs' own description.
        for name in ("open_loop_duration", "shape_interval"):
            check_time(name, getattr(self, name))
        for name in ("motor_step_voltage", "actuator_step_voltage"):
            if getattr(self, name) is not None:
                value = check_real(name, getattr(self, name))
                if value == 0.0:
                    raise InputError(f"{name}: must be non-zero, got {value!r}")
        runs = {(p, c): self.run(p, c) for p in PAPER_PLANTS for c in self.controllers}
        run = runs["fem", _MPC]  # the largest record: the MPC's predictions
        for name, duration in (("closed_loop_duration", self.closed_loop_duration),
                               ("open_loop_duration", self.open_loop_duration)):  # fmt: skip
            try:
                check_memory(run.with_changes({"manoeuvre.duration": duration}))
            except InputError as err:
                raise _setup_error(err, name) from None

    @property
    def controllers(self) -> tuple[str, ...]:
        """The closed-loop runs' controllers: ``"mpc"`` and the baselines, in order."""
        return (_MPC, *self._baselines)

    @property
    def _baselines(self) -> tuple[str, ...]:
        if self.baselines is not None:
            return self.baselines
        return tuple(b for b in PAPER_BASELINES if b not in self.left_out)

    @property
    def left_out(self) -> dict[str, str]:
        """Default baselines this rig cannot have, with the reason (empty when
        ``baselines`` is given: an explicit PI on a frictionless rig is an error)."""
        if self.baselines is not None or self.rig.first_order_hub.friction > 0.0:
            return {}
        return {
            "pi": "the rig has no viscous friction (hub.friction = 0), and the PI's "
            "symmetric optimum tunes on the lag J / B_m"
        }

    def run(self, plant: str = "fem", controller: str = _MPC) -> RunSpec:
        """The description of one of the paper's runs (:class:`studies.run.RunSpec`).

        Parameters
        ----------
        plant : {"reduced", "fem"}
            The truth plant.
        controller : {"mpc", "pi", "pd"}
            The controller (the open-loop runs use only the plant).

        The predictor is the rig itself (no parameter errors, the rig's tip mass known to
        the designer) with ``predictor_modes`` modes; the manoeuvre is the closed-loop
        positioning run to ``set_point_deg``.

        Raises
        ------
        InputError
            Naming this setup's field (``Ts``, ``p``, ``closed_loop_duration``, ...).
        """
        try:
            return RunSpec.from_dict(
                {
                    "plant": plant,
                    "fem_elements": self.fem_elements,
                    "process_modes": self.process_modes,
                    "truth": self.rig,
                    "predictor": {"n_modes": self.n_modes, "tip_mass": self.rig.tip_mass},
                    "controller": {
                        "kind": controller,
                        "Ts": self.Ts,
                        **({} if self.p is None else {"p": self.p}),
                        "m": self.m,
                        **({"tuning": self.tuning} if controller == _MPC and self.tuning else {}),
                    },
                    "manoeuvre": {
                        "set_point_deg": self.set_point_deg,
                        "duration": self.closed_loop_duration,
                    },
                }
            )
        except InputError as err:
            raise _setup_error(err) from None

    @property
    def n_modes(self) -> int:
        """The predictor's flexible modes: ``predictor_modes``, or the design rule's
        (``studies.mpc_design.predictor_modes``) where it is None."""
        if self.predictor_modes is not None:
            return self.predictor_modes
        from studies.mpc_design import predictor_modes

        try:
            return predictor_modes(self.rig, self.Ts)
        except InputError as err:
            raise _setup_error(err) from None

    @property
    def open_loop_steps(self) -> dict[str, tuple[float, float]]:
        """The open-loop tests (Figs. 4 and 5): run name -> requested [v_m, v_p], V."""
        limits = self.rig.amplifier
        motor = self.motor_step_voltage
        if motor is None:
            motor = OPEN_LOOP_STEP_FRACTIONS["v_m"] * limits.motor_voltage_max
        piezo = self.actuator_step_voltage
        if piezo is None:
            piezo = OPEN_LOOP_STEP_FRACTIONS["v_p"] * limits.piezo_voltage_max
        arrays = (0.0,) * len(self.rig.actuators)  # the array actuators stay at 0 V
        return {
            "open_loop_motor": (float(motor), 0.0, *arrays),
            "open_loop_actuator": (0.0, float(piezo), *arrays),
        }

    @property
    def set_point_rad(self) -> float:
        """The set point, rad (57 degrees = 0.9948 rad)."""
        return math.radians(self.set_point_deg)

    @property
    def reference(self) -> np.ndarray:
        """Output reference [v_theta, v_oc, ...], V: encoder voltage of the set point, no
        strain; the rig's sensor arrays at rest at the set point (issue 20)."""
        return self.rig.rest_outputs(self.set_point_rad)


def _check_baselines(value: Any) -> tuple[str, ...] | None:
    """None, or a sequence of distinct names of :data:`PAPER_BASELINES` -> a tuple."""
    if value is None:
        return None
    items = [value] if isinstance(value, str) else value
    bad = InputError(
        f"baselines: must be a list of distinct names of {list(PAPER_BASELINES)} (or empty), "
        f"got {value!r}"
    )
    if not isinstance(items, list | tuple) or not all(isinstance(b, str) for b in items):
        raise bad
    if any(b not in PAPER_BASELINES for b in items) or len(set(items)) != len(items):
        raise bad
    return tuple(items)


def _setup_error(err: InputError, key: str | None = None) -> InputError:
    """A run's error under the setup's field name (``controller.Ts: ...`` -> ``Ts: ...``)."""
    text = str(err)
    found, _, rest = text.partition(": ")
    name = key or _SETUP_FIELDS.get(found)
    return type(err)(f"{name}: {rest}") if name and rest else err


def _check_plant(kind: str) -> str:
    if kind not in PAPER_PLANTS:
        raise InputError(f"plant: must be one of {list(PAPER_PLANTS)}, got {kind!r}")
    return kind


def make_plant(kind: str, setup: PaperSetup) -> Plant:
    """A fresh plant: ``"reduced"`` (the paper's N-mode process) or ``"fem"`` (the truth);
    :func:`studies.build.build_plant` of :meth:`PaperSetup.run`."""
    # The reduced process also reports its modal beam shape, for the recording's beam view.
    plant = build_plant(setup.run(_check_plant(kind)))
    return with_beam_shape(plant)  # type: ignore[arg-type,return-value]


def make_paper_controllers(setup: PaperSetup) -> dict[str, Controller]:
    """The setup's controllers: the MPC on its predictor and each baseline
    (``setup.controllers``; :func:`studies.build.build_controller` of
    :meth:`PaperSetup.run`)."""
    return {name: build_controller(setup.run("reduced", name)) for name in setup.controllers}


def _label(kind: str) -> str:
    """A kind's name in legends, figures and the summary (its registry label)."""
    from studies.registry import CONTROLLERS, PLANTS

    entry = CONTROLLERS.get(kind) or PLANTS.get(kind)
    return entry.label if entry is not None else kind


class PaperInterrupted(KeyboardInterrupt):
    """The paper job was stopped by a signal; the runs it finished are kept.

    ``paper.rrd`` is closed as a valid recording of the finished runs and each of them is in
    ``runs/``; the figures and the summary, which need every run, are not written.

    Parameters
    ----------
    signum : int
        The signal (SIGINT for Ctrl-C, SIGTERM).
    finished : sequence of str
        The runs finished (``plant/run``).
    total : int
        The runs of the job.
    out : Path
        The output folder.
    """

    def __init__(self, signum: int, finished: Sequence[str], total: int, out: Path) -> None:
        self.signum = int(signum)
        self.finished = tuple(finished)
        self.total = total
        kept = (
            f"{out / 'paper.rrd'} and {out / 'runs'} hold the {len(finished)} finished run(s)"
            if finished
            else "no run finished"
        )
        super().__init__(
            f"interrupted by {_signal.Signals(self.signum).name} after {len(finished)} of "
            f"{total} runs: {kept}; the figures and summary were not written (re-run the "
            "command for them)"
        )


def run_paper(
    setup: PaperSetup,
    out_dir: str | Path,
    plants: Sequence[str] = PAPER_PLANTS,
    *,
    quiet: bool = False,
    spawn: bool = False,
    connect: str | None = None,
    progress_stream: Any = None,
    rig_file: str | Path | None = None,
) -> dict[str, Any]:
    """Run the paper's study and write every output to ``out_dir``.

    Parameters
    ----------
    setup : PaperSetup
        Rig and the paper's settings.
    out_dir : path
        Output folder (created).
    plants : sequence of {"reduced", "fem"}
        Which plants to run on.
    quiet : bool
        No progress output.
    spawn : bool
        Also open a Rerun viewer and stream every run to it while it is computed.
    connect : str, optional
        Also stream every run, while it is computed, to the Rerun viewer at this address
        (``rerun+http://HOST:PORT/proxy``). ``paper.rrd`` is written in every case.
    rig_file : path, optional
        The rig file ``setup.rig`` was read from (``--config``), named in the summary.

    Returns
    -------
    dict
        The content of ``summary.json``.
    """
    if connect is not None:
        from studies.recording import probe_viewer

        probe_viewer(connect)  # a viewer that is not there fails before any work
    plants = tuple(_check_plant(kind) for kind in plants)
    if not plants:
        raise InputError("plants: must name at least one plant")
    out = prepare_folder(out_dir, "out_dir")
    prepare_folder(out / "runs", "out_dir")
    wall0 = time.perf_counter()
    samples = {
        "open": round(setup.open_loop_duration / setup.Ts),
        "closed": round(setup.closed_loop_duration / setup.Ts),
    }
    n_open, n_closed = len(setup.open_loop_steps), len(setup.controllers)
    prog = Progress(
        len(plants) * (n_open * samples["open"] + n_closed * samples["closed"]),
        unit="sample",
        statuses=("done", "failed"),
        desc="Table I",
        enabled=not quiet,
        stream=progress_stream,
    )

    table = _table_one(setup, plants)
    _write_table_one(out / "table1.csv", table)

    runs: dict[str, Trajectory] = {}
    rig = setup.rig
    open_loop = setup.open_loop_steps
    controllers = setup.controllers
    built = {
        (kind, name): build_run(setup.run(kind, name), memory=False)
        for kind in plants
        for name in controllers
    }

    reported = {"samples": 0}  # of the current run, on the bar

    def advance(k: int, n: int) -> None:
        prog.update(k - reported["samples"])
        reported["samples"] = k

    def finish(key: str, traj: Trajectory, n: int) -> None:
        # A run that stopped early still advances the bar by its whole length.
        prog.update(n - reported["samples"], status="done" if traj.error is None else "failed")
        reported["samples"] = 0
        traj.save(out / "runs" / f"{key.replace('/', '_')}.npz")  # kept if interrupted later
        runs[key] = traj

    from studies.recording import RecordingSession

    # The recording is written, and streamed with spawn/connect, while the runs are made.
    plan = [f"{k}/{r}" for k in plants for r in (*open_loop, *controllers)]
    recording = RecordingSession(
        out / "paper.rrd",
        rig,
        set_point=setup.set_point_rad,
        plan=plan,
        spawn=spawn,
        connect=connect,
    )
    try:
        with recording:  # closed even if a run raises: the file holds the runs made so far
            for kind in plants:
                for name, u_step in open_loop.items():
                    prog.stage(f"{kind}: {name.replace('_', ' ')} {max(u_step, key=abs):g} V")
                    u = np.array(u_step)
                    key = f"{kind}/{name}"
                    traj = simulate(
                        make_plant(kind, setup),
                        OpenLoop(lambda t, u=u: u, setup.Ts),
                        setup.reference,
                        setup.open_loop_duration,
                        setup.Ts,
                        shape_interval=setup.shape_interval,
                        meta={"plant": kind, "run": name},
                        progress=advance,
                        on_sample=recording.live(key),
                    )
                    recording.add(key, traj)
                    finish(key, traj, samples["open"])
                for ctrl_name in controllers:
                    prog.stage(f"{kind}: {_label(ctrl_name)} to {setup.set_point_deg:g} deg")
                    key = f"{kind}/{ctrl_name}"
                    traj = simulate_run(  # the run's reference, duration, Ts, loop, seed
                        built[kind, ctrl_name],
                        make_plant(kind, setup),
                        shape_interval=setup.shape_interval,
                        meta={
                            "plant": kind,
                            "run": ctrl_name,
                            "set_point_rad": setup.set_point_rad,
                        },
                        progress=advance,
                        on_sample=recording.live(key),
                    )
                    recording.add(key, traj)
                    finish(key, traj, samples["closed"])
    except KeyboardInterrupt as err:  # Ctrl-C, or SIGTERM through the CLI (studies.cli)
        prog.close()
        signum = getattr(err, "signum", _signal.SIGINT)
        raise PaperInterrupted(signum, list(runs), len(plan), out) from None

    metrics = {
        key: positioning_metrics(traj, setup.set_point_rad, rig)
        for key, traj in runs.items()
        if key.split("/")[1] in controllers
    }
    prog.stage("figures, summary")
    figures = _write_figures(out, runs, setup, plants)
    mpc_design = getattr(built[plants[0], _MPC].controller, "design", None)
    summary = {
        "setup": _setup_dict(setup, mpc_design),
        "plants": list(plants),
        "table1": table,
        "metrics": metrics,
        "metric_units": metric_units(),
        "errors": {k: t.error for k, t in runs.items() if t.error is not None},
        "figures": figures,
        "paragraphs": _paragraphs(table, runs, metrics, setup, plants),
        "wall_time_s": time.perf_counter() - wall0,
    }
    if rig_file is not None:
        summary["rig_file"] = str(rig_file)
    if setup.left_out:
        summary["left_out"] = setup.left_out
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=_json_default))
    (out / "summary.md").write_text(_summary_markdown(summary))
    prog.close()
    if not quiet:
        print(
            f"done in {summary['wall_time_s']:.1f} s; results in {out}",
            file=prog.stream,
            flush=True,
        )
    return summary


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def _setup_dict(setup: PaperSetup, design: Any = None) -> dict[str, Any]:
    d = asdict(setup)
    d["rig"] = setup.rig.to_dict()
    d["predictor_modes"] = setup.n_modes  # given or the design rule's
    if design is not None:  # what the MPC's design derived (studies.mpc_design.MPCDesign)
        d["p"] = design.p
        d["design"] = design.text()
    d["open_loop_steps"] = {k: list(v) for k, v in setup.open_loop_steps.items()}  # requested
    d["tuning"] = setup.tuning or _default_tuning()
    d["controllers"] = list(setup.controllers)
    return d


def _default_tuning() -> str:
    from studies.controllers import DEFAULT_TUNING

    return DEFAULT_TUNING


# ---------------------------------------------------------------------- Table I
def _table_one(setup: PaperSetup, plants: Sequence[str]) -> dict[str, list[float]]:
    rig = setup.rig
    beam = rig.beam
    roots = clamped_free_roots(4)
    wave_speed = math.sqrt(beam.bending_stiffness / beam.mass_per_length)
    # The paper's printed values describe its beam only: beside another beam's they would
    # read as a comparison they are not (issue 20 item 7).
    printed = beam == RigSpec.paper().beam
    table: dict[str, list[float]] = {
        "mode": [1.0, 2.0, 3.0, 4.0],
        "lambda_L": roots.tolist(),
        **({"lambda_L_paper": list(TABLE_I_PRINTED["lambda_L"])} if printed else {}),
        "omega_clamped_closed_form": (wave_speed * (roots / beam.length) ** 2).tolist(),
        **({"omega_clamped_paper": list(TABLE_I_PRINTED["omega"])} if printed else {}),
        "omega_free_reduced_N4": AssumedModesModel(rig, 4).natural_frequencies()[:4].tolist(),
        "omega_free_reduced_N8": AssumedModesModel(rig, 8).natural_frequencies()[:4].tolist(),
        "omega_free_reduced_paper_coupling": _printed_coupling_frequencies(rig),
    }
    if rig.tip_mass > 0.0:
        # (15) is the bare beam's; the cantilever carrying the tip body has its own exact
        # frequencies (the stepped-beam transfer matrices with the body's end conditions),
        # the ones the FEM's clamped column is to be read against.
        table["omega_clamped_tip_body_exact"] = (
            SteppedBeam.from_rig(rig).frequencies(4, hub="clamped").tolist()
        )
    if "fem" in plants:
        fem = make_plant("fem", setup)
        table["omega_clamped_fem"] = fem.natural_frequencies(hub="clamped", n=4).tolist()  # type: ignore[attr-defined]
        table["omega_free_fem"] = fem.natural_frequencies(hub="free", n=4).tolist()  # type: ignore[attr-defined]
    return table


def _printed_coupling_frequencies(rig: RigSpec) -> list[float]:
    """Free-hub omega_1..4 (rad/s) with the printed coupling (E1), N = 8; NaN for a rig on
    which that term makes the mass matrix indefinite (the reduced model refuses it, e.g.
    with the films' mass, I6): the column stays, empty, and the paragraph says why."""
    try:
        model = AssumedModesModel(rig, 8, coupling="paper")
    except InputError:
        return [math.nan] * 4
    return model.natural_frequencies()[:4].tolist()


def _write_table_one(path: Path, table: dict[str, list[float]]) -> None:
    names = list(table)
    data = np.column_stack([table[n] for n in names])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")


# ---------------------------------------------------------------------- figures
def _columns_csv(path: Path, columns: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
    """CSV of several (time, value) series on the longest time grid (NaN-padded)."""
    longest = max((t for t, _ in columns.values()), key=len)
    data = [longest]
    for _, v in columns.values():
        col = np.full(longest.shape, np.nan)
        col[: v.size] = v
        data.append(col)
    header = ",".join(["time_s", *columns])
    np.savetxt(path, np.column_stack(data), delimiter=",", header=header, comments="", fmt="%.10g")


#: Points of a plotted line at most. A figure is 840 pixels wide: a longer run (100 s or
#: more at the paper's Ts) is drawn as its envelope (every point of an hour's runs took
#: Matplotlib 135 MB more); the CSV beside the figure has every point.
_PLOT_POINTS = 10_000


def _thinned(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` to plot, shape (n,) each: the line itself up to :data:`_PLOT_POINTS`
    points, else its envelope (each of about ``_PLOT_POINTS / 2`` consecutive buckets'
    least and greatest point, in time order, and the points after the last whole bucket)."""
    n = len(t)
    if n <= _PLOT_POINTS:
        return t, y
    size = math.ceil(2 * n / _PLOT_POINTS)
    whole = n // size * size
    buckets = np.asarray(y[:whole]).reshape(-1, size)
    lo, hi = np.argmin(buckets, axis=1), np.argmax(buckets, axis=1)
    start = np.arange(len(buckets)) * size
    index = np.stack([start + np.minimum(lo, hi), start + np.maximum(lo, hi)], axis=1)
    index = np.concatenate([index.ravel(), np.arange(whole, n)])
    return t[index], y[index]


#: The colours of the paper's plants in the figures (the paper's process blue, the truth red).
_STYLE = {"reduced": {"color": "tab:blue"}, "fem": {"color": "tab:red"}}


def _plant_label(kind: str, setup: PaperSetup) -> str:
    """A paper plant's name in figures and paragraphs: its registry label, with the model's
    modes for the reduced process (``"4-mode reduced process"``, ``"FEM truth"``)."""
    from studies.registry import PLANTS

    entry = PLANTS[kind]
    return f"{setup.process_modes}-mode {entry.label}" if entry.approximate else entry.label


def _write_figures(
    out: Path, runs: dict[str, Trajectory], setup: PaperSetup, plants: Sequence[str]
) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written: list[str] = []

    def save(fig: Any, name: str, columns: dict[str, tuple[np.ndarray, np.ndarray]]) -> None:
        fig.tight_layout()
        fig.savefig(out / f"{name}.png", dpi=120)
        plt.close(fig)
        _columns_csv(out / f"{name}.csv", columns)
        written.append(name)

    label = {kind: _plant_label(kind, setup) for kind in plants}
    for fig_name, run in (("fig4_motor_step", "open_loop_motor"),
                          ("fig5_actuator_step", "open_loop_actuator")):  # fmt: skip
        title = _step_text(setup, runs, run, plants)
        fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
        cols = {}
        # The paper's lower panel is the sensor film's voltage; a rig without that film
        # (v_oc reads 0 V, C4) shows the tip deflection instead, the vibration it would see.
        if setup.rig.sensor is not None:
            lower, unit, scale, ylabel = "v_oc", "V", 1e3, "sensor voltage v_oc (mV)"
        else:
            lower, unit, scale = "tip_deflection", "m", 1e3
            ylabel = "tip deflection w(L) (mm)\n(the rig has no sensor film)"
        for kind in plants:
            tr = runs[f"{kind}/{run}"]
            ax1.plot(*_thinned(tr.time, tr.theta), label=label[kind], **_STYLE[kind])
            shown = tr.signals[lower] * scale
            ax2.plot(*_thinned(tr.time, shown), label=label[kind], **_STYLE[kind])
            cols[f"{kind}_theta_rad"] = (tr.time, tr.theta)
            cols[f"{kind}_{lower}_{unit}"] = (tr.time, tr.signals[lower])
        ax1.set_ylabel("joint angle theta (rad)")
        ax2.set_ylabel(ylabel)
        ax2.set_xlabel("time (s)")
        ax1.set_title(f"Open loop: {title}")
        ax1.legend()
        for ax in (ax1, ax2):
            ax.grid(alpha=0.3)
        save(fig, fig_name, cols)

    for fig_name, signal, scale, ylabel in (
        ("fig6_joint_angle", "theta", 180.0 / math.pi, "joint angle theta (deg)"),
        ("fig7_tip_displacement", "tip_deflection", 1e3, "tip displacement w(L) (mm)"),
    ):
        fig, ax = plt.subplots(figsize=(7, 4))
        cols = {}
        for kind in plants:
            for ctrl in setup.controllers:
                tr = runs[f"{kind}/{ctrl}"]
                ax.plot(
                    *_thinned(tr.time, tr.signals[signal] * scale),
                    _DASH[ctrl],
                    label=f"{_label(ctrl)}, {label[kind]}",
                    **_STYLE[kind],
                )
                cols[f"{kind}_{ctrl}_{signal}"] = (tr.time, tr.signals[signal])
        if signal == "theta":
            ax.axhline(setup.set_point_deg, color="k", lw=0.8, alpha=0.5, label="set point")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(ylabel)
        ax.set_title(_comparison_title(setup.controllers))
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        save(fig, fig_name, cols)

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    cols = {}
    amp = setup.rig.amplifier
    for kind in plants:
        tr = runs[f"{kind}/{_MPC}"]
        for ax, j in ((ax1, 0), (ax2, 1)):
            t, u = _thinned(tr.sample_time, tr.command[:, j])
            name = f"{label[kind]}, v_p" if j == 1 and setup.rig.actuators else label[kind]
            ax.step(t, u, where="post", label=name, **_STYLE[kind])
        cols[f"{kind}_v_m_V"] = (tr.sample_time, tr.command[:, 0])
        cols[f"{kind}_v_p_V"] = (tr.sample_time, tr.command[:, 1])
        for j, name in enumerate(tr.inputs[2:], start=2):  # the array actuators (issue 20)
            style = {**_STYLE[kind], "ls": "--"}
            ax2.step(tr.sample_time, tr.command[:, j], where="post", label=f"{label[kind]}, {name}",
                     **style)  # fmt: skip
            cols[f"{kind}_{name}_V"] = (tr.sample_time, tr.command[:, j])
    for ax, lo, hi in (
        (ax1, amp.motor_voltage_min, amp.motor_voltage_max),
        (ax2, amp.piezo_voltage_min, amp.piezo_voltage_max),
    ):
        ax.axhline(lo, color="k", lw=0.6, ls=":")
        ax.axhline(hi, color="k", lw=0.6, ls=":")
        ax.grid(alpha=0.3)
    ax1.set_ylabel("motor voltage v_m (V)")
    if setup.rig.actuators:
        ax2.set_ylabel("actuator voltages (V)")
        ax2.legend(fontsize=8)
    else:
        ax2.set_ylabel("actuator voltage v_p (V)")
    ax2.set_xlabel("time (s)")
    ax1.set_title("MPC inputs (dotted: amplifier limits)")
    ax1.legend()
    save(fig, "fig8_mpc_voltages", cols)
    return written


# ---------------------------------------------------------------------- summary text
def _fmt(value: float, unit: str = "", digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    return f"{value:.{digits}g}{(' ' + unit) if unit else ''}"


def _paragraphs(
    table: dict[str, list[float]],
    runs: dict[str, Trajectory],
    metrics: dict[str, dict[str, Any]],
    setup: PaperSetup,
    plants: Sequence[str],
) -> dict[str, str]:
    w_cf = table["omega_clamped_closed_form"]
    w_fr = table["omega_free_reduced_N8"]
    text = {}

    def listing(values: Sequence[float], spec: str = ".3f") -> str:
        return ", ".join(format(v, spec) for v in values)

    line = (
        f"Table I. The clamped-free roots lambda_i L are {listing(table['lambda_L'], '.4f')} "
        f"and (15) gives clamped omega_i = {listing(w_cf)} rad/s"
        + (
            f" (the paper prints {listing(table['omega_clamped_paper'], 'g')})"
            if "omega_clamped_paper" in table
            else " (this rig's beam: the paper's printed values are for its own beam)"
        )
        + (
            f"; that is the beam alone: with this rig's tip body the cantilever's exact "
            f"frequencies are {listing(table['omega_clamped_tip_body_exact'])} rad/s"
            if "omega_clamped_tip_body_exact" in table
            else ""
        )
        + ". These are cantilever frequencies "
        f"(E5): with the hub free the reduced model (N = 8) gives {listing(w_fr)} rad/s"
    )
    printed = table["omega_free_reduced_paper_coupling"][0]
    if math.isfinite(printed):
        line += (
            f", and the paper's printed coupling (E1) would give {printed:.3f} rad/s for the "
            "first."
        )
    else:
        line += (
            "; the paper's printed coupling (E1) makes this rig's mass matrix indefinite "
            "(no frequencies: the column is empty)."
        )
    if "omega_free_fem" in table:
        w_fem = table["omega_free_fem"]
        rel = [100 * (a / b - 1) for a, b in zip(w_fem, w_fr, strict=True)]
        line += (
            f" The FEM gives free-hub {listing(w_fem)} rad/s "
            f"({listing(rel, '+.2f')} % from the reduced model)."
        )
    text["table1"] = line

    for fig, run in (("fig4_motor_step", "open_loop_motor"),
                     ("fig5_actuator_step", "open_loop_actuator")):  # fmt: skip
        what = _step_text(setup, runs, run, plants)
        parts = []
        for kind in plants:
            tr = runs[f"{kind}/{run}"]
            parts.append(
                f"{_plant_label(kind, setup)}: theta({tr.time[-1]:.1f} s) = "
                f"{tr.theta[-1]:.4g} rad, "
                f"peak |v_oc| = {np.max(np.abs(tr.signals['v_oc'])) * 1e3:.3g} mV, "
                f"peak |w(L)| = {np.max(np.abs(tr.tip_deflection)) * 1e3:.3g} mm"
            )
        text[fig] = f"Open loop, {what}. " + "; ".join(parts) + "."
        if run == "open_loop_actuator":
            lam = _first_flexible_eigenvalue(AssumedModesModel(setup.rig, setup.process_modes))
            text[fig] += (
                f" The joint angle stays within "
                f"{max(np.max(np.abs(runs[f'{k}/{run}'].theta)) for k in plants) * 1e3:.2g} "
                "mrad: the actuator barely moves the joint, as the paper says. What rings is "
                f"the first free-hub mode, damped by the hub friction: eigenvalue "
                f"{lam.real:.3f} +/- {abs(lam.imag):.3f}j rad/s of the reduced process "
                f"(damping ratio {-lam.real / abs(lam):.3f}, where the beam alone has "
                f"{setup.rig.damping_ratio:g})."
            )
            if len(plants) == 2 and all(runs[f"{k}/{run}"].time[-1] > 1.0 for k in plants):
                tail = {
                    k: runs[f"{k}/{run}"].signals["v_oc"][runs[f"{k}/{run}"].time > 1.0]
                    for k in plants
                }
                text[fig] += (
                    f" The mean sensor voltage after 1 s is "
                    f"{np.mean(tail['reduced']) * 1e3:.3g} mV on the reduced process and "
                    f"{np.mean(tail['fem']) * 1e3:.3g} mV on the FEM: the modal series of the "
                    "sensor's slope difference converges slowly (docs/reduced_model.md), and "
                    "the reduced process's modal damping leaves its 2nd mode ringing, which "
                    "the FEM's stiffness-proportional damping (G7) damps "
                    f"{w_cf[1] / w_cf[0]:.1f} times harder (omega_2 / omega_1)."
                )

    for fig, keys in (
        ("fig6_joint_angle", ("settling_time_s", "overshoot_percent", "steady_state_error_rad")),
        ("fig7_tip_displacement", ("peak_tip_deflection_m", "residual_vibration_m")),
        ("fig8_mpc_voltages", ("peak_v_m_V", "peak_v_p_V", "bound_violations")),
    ):
        parts = []
        for kind in plants:
            for ctrl in setup.controllers if fig != "fig8_mpc_voltages" else (_MPC,):
                m = metrics[f"{kind}/{ctrl}"]
                vals = ", ".join(f"{k} = {_fmt(m[k])}" for k in keys)
                parts.append(f"{_label(ctrl)} on the {_plant_label(kind, setup)}: {vals}")
        text[fig] = "; ".join(parts) + "."
        if fig == "fig7_tip_displacement":
            for kind in plants:
                mpc = metrics[f"{kind}/{_MPC}"]
                ratios = []
                for base in setup.controllers[1:]:
                    b = metrics[f"{kind}/{base}"]
                    if b["residual_vibration_m"] > 0 and b["peak_tip_deflection_m"] > 0:
                        ratios.append(
                            f"{mpc['peak_tip_deflection_m'] / b['peak_tip_deflection_m']:.2f} x "
                            f"the {_label(base)}'s peak tip deflection and "
                            f"{mpc['residual_vibration_m'] / b['residual_vibration_m']:.3f} x its "
                            "residual vibration"
                        )
                if ratios:
                    text[fig] += (
                        f" On the {_plant_label(kind, setup)} the MPC has "
                        + "; ".join(ratios) + "."
                    )
        if fig == "fig6_joint_angle" and setup.left_out:
            text[fig] += "".join(
                f" No {_label(b)} run: {why}." for b, why in setup.left_out.items()
            )
    return text


def _comparison_title(controllers: Sequence[str]) -> str:
    """Figs. 6-7's title: ``"MPC (line) vs PI (dashed), PD (dotted)"``."""
    names = {"-": "line", "--": "dashed", ":": "dotted"}
    parts = [f"{_label(c)} ({names[_DASH[c]]})" for c in controllers]
    return parts[0] + (" vs " + ", ".join(parts[1:]) if parts[1:] else "")


def _step_text(
    setup: PaperSetup, runs: dict[str, Trajectory], run: str, plants: Sequence[str]
) -> str:
    """An open-loop test as it was applied: ``"40 V motor step"``; the requested and the
    applied voltage when the amplifier clipped it (``"10 V motor step (40 V requested,
    clipped to the amplifier's limit)"``), or that the rig has no actuator."""
    j = 0 if run == "open_loop_motor" else 1
    name, signal = ("motor", "v_m") if j == 0 else ("actuator", "v_p")
    requested = setup.open_loop_steps[run][j]
    if j == 1 and setup.rig.actuator is None:
        return f"{requested:g} V actuator step (the rig has no actuator: v_p moves nothing)"
    applied = max(
        (float(np.max(np.abs(runs[f"{k}/{run}"].signals[signal]))) for k in plants),
        default=abs(requested),
    )
    applied = math.copysign(applied, requested)
    if abs(applied - requested) <= 1e-9 * abs(requested):
        return f"{requested:g} V {name} step"
    return (
        f"{applied:.3g} V {name} step ({requested:g} V requested, clipped to the amplifier's "
        "limit)"
    )


def _first_flexible_eigenvalue(model: AssumedModesModel) -> complex:
    """The eigenvalue (rad/s) of the model's lowest oscillating mode, upper half plane."""
    a, *_ = model.state_space()
    eig = np.linalg.eigvals(a)
    oscillating = eig[eig.imag > 1e-9]
    return complex(oscillating[np.argmin(np.abs(oscillating))])


def _baseline_text(baselines: Sequence[str]) -> str:
    """``"the PI and the PD"``, ``"no baseline"``."""
    names = [f"the {_label(b)}" for b in baselines]
    return " and ".join(names) if names else "no baseline"


def _summary_markdown(summary: dict[str, Any]) -> str:
    setup = summary["setup"]
    lines = [
        "# Paper reproduction: summary",
        "",
        (
            f"Rig: the rig file `{summary['rig_file']}` (docs/rigs.md). "
            if "rig_file" in summary
            else "Rig: the paper's (Tables II-IV, docs/modeling.md G1-G8) unless `--config` "
            "changed it. "
        )
        + f"Ts = {setup['Ts']} s, p = {setup['p']}, m = {setup['m']}, "
        f"MPC tuning {setup['tuning']!r}, "
        f"compared with {_baseline_text(setup['controllers'][1:])}, "
        f"{setup['predictor_modes']}-mode predictor, {setup['process_modes']}-mode reduced "
        f"process, set point {setup['set_point_deg']} deg. Plants: {', '.join(summary['plants'])}. "
        f"Wall time {summary['wall_time_s']:.1f} s."
        + (f" MPC design: {setup['design']}." if setup.get("design") else ""),
        "",
        "## Table I",
        "",
    ]
    table = summary["table1"]
    names = [n for n in table if n != "mode"]
    lines.append("| mode | " + " | ".join(names) + " |")
    lines.append("|---" * (len(names) + 1) + "|")
    for i in range(4):
        lines.append(f"| {i + 1} | " + " | ".join(f"{table[n][i]:.4f}" for n in names) + " |")
    lines += ["", summary["paragraphs"]["table1"], "", "## Positioning metrics", ""]
    units = summary["metric_units"]
    runs = list(summary["metrics"])
    lines.append("| metric | unit | " + " | ".join(runs) + " |")
    lines.append("|---" * (len(runs) + 2) + "|")
    for key, unit in units.items():
        row = [
            _fmt(summary["metrics"][r][key], digits=4)
            if not isinstance(summary["metrics"][r][key], bool)
            else str(summary["metrics"][r][key])
            for r in runs
        ]
        lines.append(f"| {key} | {unit} | " + " | ".join(row) + " |")
    if summary["errors"]:
        lines += ["", "## Runs that stopped early", ""]
        lines += [f"- `{k}`: {v}" for k, v in summary["errors"].items()]
    lines += ["", "## Figures", ""]
    for fig in summary["figures"]:
        lines += [f"### {fig}", "", f"![{fig}]({fig}.png)", "", summary["paragraphs"][fig], ""]
    return "\n".join(lines) + "\n"
