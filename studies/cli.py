"""Command line: ``python -m studies paper | mismatch | experiment | identify`` (console script
``flexlink-studies``)."""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import sys
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from fem_plant.errors import InputError, RunError

__all__ = ["main"]


def _folder(text: str) -> Path:
    """An --out folder: an empty one would be the current folder (Path("") is ".")."""
    if not text.strip():
        raise argparse.ArgumentTypeError(f"must name a folder, got {text!r}")
    return Path(text)


#: The paper job's settings that a rig of one's own may need other than the paper's:
#: (option, PaperSetup field, type, metavar, help). Default: the paper's value.
_PAPER_OPTIONS = (
    ("--set-point", "set_point_deg", float, "DEG", "positioning set point in degrees (57)"),
    ("--ts", "Ts", float, "S", "controller sample time in s (0.01)"),
    (
        "--horizon", "p", int, "P",
        "MPC prediction horizon in samples (derived by G5's rule: 70 on the paper's rig)",
    ),
    ("--control-horizon", "m", int, "M", "MPC control horizon in samples (5)"),
    ("--tuning", "tuning", str, "NAME", "MPC tuning: balanced or robust (balanced)"),
    (
        "--predictor-modes", "predictor_modes", int, "N",
        "flexible modes of the MPC's model (derived: every free-hub mode of at least 20 "
        "samples per period, at least 1: 1 on the paper's rig)",
    ),
    (
        "--motor-step", "motor_step_voltage", float, "V",
        "open-loop motor step in V (80 %% of the rig's motor limit: the paper's 40 V of 50 V)",
    ),
    (
        "--actuator-step", "actuator_step_voltage", float, "V",
        "open-loop actuator step in V (the rig's actuator limit: the paper's 200 V)",
    ),
    (
        "--baselines", "baselines", lambda text: _baselines(text), "LIST",
        "controllers the MPC is compared with, comma-separated: pi, pd or none (pi,pd; the "
        "PI only where the rig has viscous friction)",
    ),
)  # fmt: skip


def _baselines(text: str) -> tuple[str, ...]:
    """``--baselines``: ``"pi,pd"`` -> ("pi", "pd"); ``"none"`` (or empty) -> ()."""
    names = [t.strip() for t in text.split(",") if t.strip()]
    return () if names == ["none"] else tuple(names)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m studies",
        description=(
            "flexlink-mpc studies: reproduce the paper, measure model mismatch, identify a "
            "rig from its own tests."
        ),
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    paper = sub.add_parser(
        "paper",
        help="reproduce the paper's Table I and Figs. 4-8 on the reduced process and the FEM",
        description=(
            "Reproduce the paper: Table I, open-loop Figs. 4-5, MPC vs PI Figs. 6-8, on the "
            "paper's 4-mode process and on the FEM truth. Writes figures (PNG + CSV), "
            "summary.md/json and the Rerun recording paper.rrd."
        ),
    )
    paper.add_argument(
        "--out", type=_folder, default=Path("results/paper"), help="output folder (results/paper)"
    )
    paper.add_argument(
        "--plant",
        default="both",
        help="which plant to run on: fem, reduced or both (both)",
    )
    paper.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="RIG",
        help='rig TOML file: complete (a film only where its table is), or base = "paper" '
        "and the fields it changes (docs/rigs.md), or the name of a shipped example rig "
        f"({', '.join(_shipped_rigs()) or 'none'}); default the paper's rig",
    )
    paper.add_argument(
        "--duration",
        type=float,
        default=None,
        help="length of every run in s (default: 2 s open loop, 5 s closed loop)",
    )
    for flag, field, kind, metavar, text in _PAPER_OPTIONS:
        paper.add_argument(
            flag, dest=field, type=kind, default=None, metavar=metavar, help=text
        )
    paper.add_argument(
        "--spawn",
        action="store_true",
        help="open a Rerun viewer and stream every run to it while it is computed",
    )
    paper.add_argument(
        "--connect",
        metavar="URL",
        default=None,
        help="stream every run while it is computed to the Rerun viewer at URL "
        "(e.g. rerun+http://127.0.0.1:9876/proxy); paper.rrd is written as well",
    )
    paper.add_argument("--quiet", action="store_true", help="no progress output")

    mismatch = sub.add_parser(
        "mismatch",
        help="run a model-mismatch study (a TOML file) and write its report",
        description=(
            "Run every case of a mismatch study on the truth, in parallel (or on a Dask "
            "cluster), resumably, and write results/<name>/report.md. STUDY is a TOML file "
            f"or the name of a shipped study ({', '.join(_shipped_studies()) or 'none'}); "
            'its top-level rig = "my_rig.toml" (relative to the study file) names the rig '
            "the truth and the predictor start from (default the paper's; docs/rigs.md)."
        ),
    )
    mismatch.add_argument("study", help="study TOML file or shipped study name")
    mismatch.add_argument(
        "--out", type=_folder, default=Path("results"), help="results root (results)"
    )
    mismatch.add_argument("--workers", type=int, default=None, help="local processes (all cores)")
    mismatch.add_argument("--scheduler", default=None, help="Dask scheduler address")
    mismatch.add_argument(
        "--connect-timeout",
        type=float,
        default=5.0,
        help="seconds to wait for the Dask scheduler (5)",
    )
    mismatch.add_argument(
        "--worker-timeout",
        type=float,
        default=60.0,
        help="seconds without a live Dask worker before the study stops (60)",
    )
    mismatch.add_argument(
        "--max-cases",
        type=int,
        default=None,
        help="largest study accepted, in cases (100000)",
    )
    mismatch.add_argument(
        "--plant", default=None, help="truth plant kind (fem, reduced; default the study's)"
    )
    mismatch.add_argument("--duration", type=float, default=None, help="run length, s")
    mismatch.add_argument("--fem-elements", type=int, default=None, help="FEM mesh elements")
    mismatch.add_argument(
        "--no-trajectories",
        action="store_true",
        help="do not save each case's trajectory (cases/<id>.npz), for very large studies",
    )
    mismatch.add_argument(
        "--retry-failed", action="store_true", help="recompute the stored cases that failed"
    )
    mismatch.add_argument(
        "--reevaluate",
        action="store_true",
        help="evaluate every stored case again from its saved trajectory (metrics, verdict) "
        "without simulating it; cases whose evaluation is out of date are re-evaluated anyway",
    )
    mismatch.add_argument(
        "--no-recording", action="store_true", help="skip the summary Rerun recording"
    )
    mismatch.add_argument(
        "--spawn",
        action="store_true",
        help="open a Rerun viewer and stream each case (metrics, time histories) and the "
        "study's progress to it as the cases finish",
    )
    mismatch.add_argument(
        "--connect",
        metavar="URL",
        default=None,
        help="stream each case as it finishes to the Rerun viewer at URL "
        "(e.g. rerun+http://127.0.0.1:9876/proxy); summary.rrd is written as well",
    )
    mismatch.add_argument("--quiet", action="store_true", help="no progress output")
    _identification_parsers(sub)
    return parser


def _identification_parsers(sub: Any) -> None:
    """``experiment`` and ``identify`` (issue 23; docs/identification.md)."""
    experiment = sub.add_parser(
        "experiment",
        help="run the recommended open-loop tests on a rig's FEM truth; write a measurement file",
        description=(
            "Run the recommended open-loop tests (a motor pulse, an actuator step; optionally "
            "a motor chirp) on the FEM truth of a rig file, with the rig's imperfections, "
            "16-bit ADCs and seeded white measurement noise, and write what a data "
            "acquisition records as a CSV measurement file (docs/identification.md)."
        ),
    )
    experiment.add_argument(
        "--config", type=Path, default=None, metavar="RIG",
        help="the truth's rig TOML file (docs/rigs.md); default the paper's rig",
    )  # fmt: skip
    experiment.add_argument(
        "--out", type=Path, default=Path("data.csv"), help="measurement file (data.csv)"
    )
    experiment.add_argument(
        "--tests", default="motor,actuator",
        help="comma-separated tests among motor, actuator, chirp (motor,actuator)",
    )  # fmt: skip
    experiment.add_argument("--duration", type=float, default=5.0, help="s per test (5)")
    experiment.add_argument("--ts", type=float, default=0.01, help="sample time in s (0.01)")
    experiment.add_argument(
        "--noise", action="append", default=None, metavar="OUTPUT=V",
        help="white noise RMS of an output in V (repeatable; default v_theta=1e-3, "
        "v_oc=2e-5); --noise none for none",
    )  # fmt: skip
    experiment.add_argument(
        "--no-quantization", action="store_true", help="no 16-bit ADCs on the outputs"
    )
    experiment.add_argument(
        "--delay", type=float, default=0.0, help="loop delay in s, in [0, Ts] (0)"
    )
    experiment.add_argument("--seed", type=int, default=0, help="noise seed (0)")
    identify = sub.add_parser(
        "identify",
        help="fit a rig's uncertain parameters to a measurement file; write the rig and a report",
        description=(
            "Grey-box identification: from a measurement file (from python -m studies "
            "experiment, or recorded on a real rig) and the data-sheet rig, fit the beam's "
            "modulus, the damping ratio, the hub's inertia and friction, the motor's torque "
            "constant, the films' d31 and the outputs' offsets by output-error maximum "
            "likelihood; write the identified rig file, a report <out>.md and figures beside "
            "it (docs/identification.md)."
        ),
    )
    identify.add_argument("data", type=Path, help="measurement file (CSV)")
    identify.add_argument(
        "--rig", type=Path, default=None, metavar="RIG",
        help="the data-sheet rig TOML file; default the paper's rig",
    )  # fmt: skip
    identify.add_argument(
        "--out", type=Path, default=Path("identified.toml"), help="rig file (identified.toml)"
    )
    identify.add_argument(
        "--fix", action="append", default=[], metavar="NAME",
        help="leave a parameter at the data sheet (repeatable), e.g. hub.torque_constant",
    )  # fmt: skip
    identify.add_argument(
        "--delay", type=float, default=None,
        help="loop delay in s (default the file's '# delay:' note, else 0)",
    )  # fmt: skip
    identify.add_argument("--modes", type=int, default=4, help="assumed modes of the model (4)")
    identify.add_argument(
        "--damping", default="stiffness", help="damping model: stiffness or modal (stiffness)"
    )
    identify.add_argument(
        "--no-static-correction", action="store_true",
        help="the model without the truncated modes' static part (S1)",
    )  # fmt: skip
    identify.add_argument("--quiet", action="store_true", help="no summary output")


def _experiment(args: argparse.Namespace) -> int:
    from fem_plant.rig import RigSpec
    from studies.experiment import ExperimentSpec, run_experiment
    from studies.measurement import write_measurement

    rig = RigSpec.from_toml(args.config) if args.config is not None else RigSpec.paper()
    noise: dict[str, float] | None = None
    if args.noise is not None:
        noise = {}
        for item in args.noise:
            if item.strip().lower() == "none":
                continue
            name, sep, value = item.partition("=")
            try:
                noise[name.strip()] = float(value) if sep else math.nan
            except ValueError:
                noise[name.strip()] = math.nan
            if not math.isfinite(noise[name.strip()]):
                raise InputError(f"--noise: must be OUTPUT=V (e.g. v_theta=1e-3), got {item!r}")
    tests = tuple(t.strip() for t in args.tests.split(",") if t.strip())
    fields = {
        "tests": ("--tests", tests), "duration": ("--duration", args.duration),
        "Ts": ("--ts", args.ts), "noise": ("--noise", noise),
        "delay": ("--delay", args.delay), "seed": ("--seed", args.seed),
    }  # fmt: skip
    try:
        spec = ExperimentSpec(
            **{k: v for k, (_, v) in fields.items()}, quantize=not args.no_quantization
        )
    except InputError as err:
        key = str(err).split(":", 1)[0].split(".", 1)[0]
        flag = fields[key][0] if key in fields else None
        raise InputError(f"{flag}: {str(err).split(': ', 1)[1]}" if flag else str(err)) from None
    data = run_experiment(rig, spec)
    if args.config is not None:
        import dataclasses

        data = dataclasses.replace(data, notes={**data.notes, "rig": str(args.config)})
    write_measurement(args.out, data)
    print(f"{args.out}: {data.notes['tests']}", file=sys.stderr)
    return 0


def _identify(args: argparse.Namespace) -> int:
    from fem_plant.rig import RigSpec
    from studies.identification import identify
    from studies.identification_report import write_identification
    from studies.measurement import optional_signals, read_measurement, rig_signals, rig_units

    rig = RigSpec.from_toml(args.rig) if args.rig is not None else RigSpec.paper()
    inputs, outputs = rig_signals(rig)
    data = read_measurement(
        args.data, inputs, outputs, units=rig_units(rig), optional=optional_signals(rig)
    )
    if args.out.suffix != ".toml":
        raise InputError(f"--out: must name a .toml rig file, got {str(args.out)!r}")
    if args.modes < 1:
        raise InputError(f"--modes: must be >= 1, got {args.modes}")
    if args.damping not in ("stiffness", "modal"):
        raise InputError(f"--damping: must be stiffness or modal, got {args.damping!r}")
    if args.delay is not None and not 0.0 <= args.delay <= data.Ts:
        raise InputError(f"--delay: must be in [0, Ts = {data.Ts:g}] s, got {args.delay}")
    import warnings

    try:
        with warnings.catch_warnings():  # the report and the summary below name them
            warnings.simplefilter("ignore")
            result = identify(
                data,
                rig,
                fixed=tuple(args.fix),
                delay=args.delay,
                n_modes=args.modes,
                damping=args.damping,
                static_correction=not args.no_static_correction,
            )
    except InputError as err:
        if str(err).startswith("fixed:"):
            raise InputError(f"--fix: {str(err).split(': ', 1)[1]}") from None
        raise
    files = write_identification(
        result,
        data,
        args.out,
        source=str(args.data),
        rig_file=str(args.rig) if args.rig is not None else "the paper's rig",
    )
    if not args.quiet:
        for i, p in enumerate(result.parameters):
            print(
                f"{p.name:22s} {result.values[i]:.5g} {p.unit} "
                f"[{result.lower[i]:.5g}, {result.upper[i]:.5g}]",
                file=sys.stderr,
            )
        for note in result.warnings:
            print(f"warning: {note}", file=sys.stderr)
        print(f"wrote {', '.join(str(f) for f in files)}", file=sys.stderr)
    return 0


def _shipped_rigs() -> list[str]:
    folder = Path(__file__).parent / "rigs"
    return sorted(p.stem for p in folder.glob("*.toml"))


def _rig_file(config: Path) -> Path:
    """``--config``: a rig file, or the name of a shipped example rig (studies/rigs)."""
    if not config.exists() and str(config) in _shipped_rigs():
        return Path(__file__).parent / "rigs" / f"{config}.toml"
    return config


def _shipped_studies() -> list[str]:
    folder = Path(__file__).parent / "configs"
    return sorted(p.stem for p in folder.glob("*.toml"))


def _mismatch(args: argparse.Namespace) -> int:
    from studies.mismatch.spec import DEFAULT_MAX_CASES, load_study
    from studies.outdir import prepare_folder

    path = Path(args.study)
    if not path.exists() and args.study in _shipped_studies():
        path = Path(__file__).parent / "configs" / f"{args.study}.toml"
    elif not path.exists():
        raise FileNotFoundError(
            f"study file not found: {path} (shipped studies: {', '.join(_shipped_studies())})"
        )
    for option, value in (
        ("--connect-timeout", args.connect_timeout),
        ("--worker-timeout", args.worker_timeout),
    ):
        if not 0 < value < float("inf"):
            raise InputError(f"{option}: must be a positive time in s, got {value}")
    overrides: dict[str, object] = {}
    if args.plant is not None:
        overrides["plant"] = args.plant
    if args.duration is not None:
        overrides["manoeuvre.duration"] = args.duration
    if args.fem_elements is not None:
        overrides["fem_elements"] = args.fem_elements
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers: must be >= 1, got {args.workers}")
    max_cases = DEFAULT_MAX_CASES if args.max_cases is None else args.max_cases
    if max_cases < 1:
        raise InputError(f"--max-cases: must be >= 1, got {max_cases}")
    spec = load_study(path, overrides, max_cases=max_cases)
    if args.connect is not None:
        from studies.recording import probe_viewer

        probe_viewer(args.connect)  # a viewer that is not there fails before any work
    from studies.mismatch.pool import check_scheduler
    from studies.mismatch.report import write_report  # the simulator, once the study is valid
    from studies.mismatch.runner import run_study

    if args.scheduler is not None:
        check_scheduler(args.scheduler)  # its form, before anything is written

    for note in spec.notes:
        print(f"note: {note}", file=sys.stderr)
    prepare_folder(args.out, "--out")
    out = prepare_folder(args.out / spec.name, "--out")
    if not args.quiet:
        where = args.scheduler or spec.scheduler
        print(
            f"study {spec.name}: {spec.n_cases} cases on the {spec.base.plant.kind} truth, "
            f"{'Dask scheduler ' + where if where else 'local'}; results in {out}",
            file=sys.stderr,
        )
    with contextlib.ExitStack() as live:
        on_case = None
        if args.spawn or args.connect is not None:
            on_case = _study_stream(live, spec.name, spec.n_cases, args.spawn, args.connect)
        results = run_study(
            spec,
            out,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=not args.quiet,
            save_trajectories=not args.no_trajectories,
            retry_failed=args.retry_failed,
            reevaluate=args.reevaluate,
            connect_timeout=args.connect_timeout,
            worker_timeout=args.worker_timeout,
            on_case=on_case,
        )
    try:
        report = write_report(out, recording=not args.no_recording)
    except OSError as err:  # the cases are saved: only the report is missing
        from studies.mismatch.runner import os_error_text

        raise RunError(
            f"writing the report failed: {os_error_text(err, out)}; all {results.saved} cases "
            f"are saved in {out}; free space and re-run the same command to write it "
            "(nothing is computed again)"
        ) from None
    if not args.quiet:
        counts = results.counts
        again = f", {results.reevaluated} re-evaluated" if results.reevaluated else ""
        print(
            f"{results.saved} cases: {counts['ok']} ok, {counts['unstable']} unstable, "
            f"{counts['failed']} failed ({results.computed} computed now{again}); "
            f"report: {report}",
            file=sys.stderr,
        )
    return 0


def _study_stream(
    live: contextlib.ExitStack, name: str, total: int, spawn: bool, connect: str | None
) -> Any:
    """A ``run_study`` listener streaming each saved case and the progress to Rerun."""
    from studies.recording import StudyStream
    from studies.trajectory import Trajectory

    stream = live.enter_context(StudyStream(name, spawn=spawn, connect=connect, total=total))

    def on_case(record: dict, trajectory: Path | None, counts: dict, n_cases: int) -> None:
        stream.case_finished(record, Trajectory.load(trajectory) if trajectory else None)
        done = sum(counts.values())
        stream.progress(done, counts["failed"], counts["unstable"], n_cases)

    return on_case


def _paper(args: argparse.Namespace) -> int:
    from fem_plant.rig import RigSpec
    from studies.outdir import prepare_folder
    from studies.paper import PAPER_PLANTS, PaperSetup, make_paper_controllers, run_paper

    if args.plant not in (*PAPER_PLANTS, "both"):
        raise InputError(
            f"--plant: must be one of {[*PAPER_PLANTS, 'both']}, got {args.plant!r}"
        )
    if args.config is not None:
        args.config = _rig_file(args.config)
    rig = RigSpec.from_toml(args.config) if args.config is not None else RigSpec.paper()
    extra: dict[str, Any] = {}
    option_of: dict[str, str] = {}  # PaperSetup field -> the option that set it
    if args.duration is not None:
        if not (args.duration > 0 and args.duration < float("inf")):
            raise InputError(f"--duration: must be a positive time in s, got {args.duration}")
        extra = {"closed_loop_duration": args.duration, "open_loop_duration": args.duration}
        option_of = dict.fromkeys(extra, "--duration")
    for flag, field, *_ in _PAPER_OPTIONS:
        if getattr(args, field) is not None:
            extra[field] = getattr(args, field)
            option_of[field] = flag
    try:
        setup = PaperSetup(rig, **extra)
    except InputError as err:
        text = str(err)
        for name, flag in option_of.items():  # the error under the option's name
            if text.startswith(f"{name}: "):
                raise type(err)(f"{flag}: {text.split(': ', 1)[1]}") from None
        raise
    plants = PAPER_PLANTS if args.plant == "both" else (args.plant,)
    make_paper_controllers(setup)  # a rig they cannot be designed for fails before any work
    if args.connect is not None:
        from studies.recording import probe_viewer

        probe_viewer(args.connect)  # a viewer that is not there fails before any work
    prepare_folder(args.out, "--out")
    summary = run_paper(
        setup,
        args.out,
        plants,
        quiet=args.quiet,
        spawn=args.spawn,
        connect=args.connect,
        rig_file=args.config,
    )
    if not args.quiet:
        errors = summary["errors"]
        for key, message in errors.items():
            print(f"warning: run {key} stopped early: {message}", file=sys.stderr)
    return 0


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised where Python would raise KeyboardInterrupt for SIGINT."""

    signum = signal.SIGTERM


def _raise_terminated(signum: int, frame: Any) -> None:
    raise _Terminated


@contextlib.contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM (SLURM, systemd, ``timeout``, Kubernetes) handled as Ctrl-C is: every job
    stops the same way under both, keeping what it finished (a study installs its own
    handler for both while it runs)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the CLI; returns the exit status.

    0 done; 1 a run failed (a lost cluster, a folder in use, a write that failed: one
    ``error:`` line); 2 bad input (any :class:`~fem_plant.errors.InputError`: one
    ``error:`` line naming the option or key); 128 + the signal number when interrupted
    (130 for Ctrl-C), after saving every finished case.
    """
    os.environ.setdefault("RERUN_ANALYTICS", "0")
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        with _sigterm_as_interrupt():
            if args.command == "paper":
                return _paper(args)
            if args.command == "mismatch":
                return _mismatch(args)
            if args.command == "experiment":
                return _experiment(args)
            if args.command == "identify":
                return _identify(args)
    except (InputError, FileNotFoundError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:
        from studies.mismatch.runner import Interrupted
        from studies.paper import PaperInterrupted

        signum = getattr(err, "signum", None) or signal.SIGINT
        if isinstance(err, PaperInterrupted):
            print(f"{err}", file=sys.stderr)
        elif isinstance(err, Interrupted):  # every finished case saved
            print("interrupted; re-run the same command to resume", file=sys.stderr)
        else:
            print(f"interrupted by {signal.Signals(signum).name}", file=sys.stderr)
        return 128 + signum
    except (RunError, OSError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    parser.error(f"unknown command {args.command!r}")
    return 2
