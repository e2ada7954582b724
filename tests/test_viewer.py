"""The recording in the real Rerun viewer, headless: what a user sees, and live streaming.

The viewer is the one rerun-sdk ships (``rerun --headless``, driven through
``rerun.Viewer``), rendering with the machine's Vulkan driver (Mesa's software rasterizer
on a machine without a GPU: Debian's ``mesa-vulkan-drivers``, which ``.ci/run`` installs).
Every screenshot is taken once the viewer's state says nothing is loading. The checks are
on the viewer's state (the blueprint's views are there, the time cursor is where it was
put) and on what each view draws (the colours of the runs it shows appear in it), not on
exact pixels. Without a usable viewer the module is skipped, unless
``FLEXLINK_REQUIRE_VIEWER=1`` (set by ``.ci/run``), where that is a failure.
"""

from __future__ import annotations

import os
import re
import time
from pathlib import Path

import numpy as np
import pytest
import rerun as rr
import rerun.blueprint as rrb

from fem_plant.rig import RigSpec
from studies.paper import PaperSetup, run_paper
from studies.recording import RecordingSession, RunInfo, recording_blueprint
from studies.recording.viewer import HeadlessViewer, ViewerUnavailable
from studies.trajectory import Trajectory

#: Mid-manoeuvre: the MPC is still moving, the PI overshooting, the beams bent.
MID = 0.6
#: A colour counts as drawn where this many pixels lie within the distance below of it.
MIN_PIXELS = 12
COLOUR_DISTANCE = 40.0
#: ... and counts as absent below this many (a drawn run covers hundreds of pixels; where a
#: line crosses the white time cursor its blend can pass for a lighter colour on a few).
STRAY_PIXELS = 60


@pytest.fixture(scope="module")
def viewer():
    try:
        v = HeadlessViewer()
    except ViewerUnavailable as exc:
        if os.environ.get("FLEXLINK_REQUIRE_VIEWER") == "1":
            raise
        pytest.skip(f"no headless Rerun viewer here: {exc}")
    yield v
    v.close()


@pytest.fixture(scope="module")
def paper(tmp_path_factory, viewer) -> Path:
    """A short paper job (both plants), streamed live to the viewer as it runs."""
    out = tmp_path_factory.mktemp("paper")
    setup = PaperSetup(RigSpec.paper(), closed_loop_duration=1.5, open_loop_duration=1.0)
    run_paper(setup, out, quiet=True, connect=viewer.url)
    return out


def _runs(out: Path) -> dict[str, Trajectory]:
    order = [
        f"{p}/{r}"
        for p in ("reduced", "fem")
        for r in ("open_loop_motor", "open_loop_actuator", "mpc", "pi", "pd")
    ]
    return {k: Trajectory.load(out / "runs" / f"{k.replace('/', '_')}.npz") for k in order}


def _views(container) -> list:
    if isinstance(container, rrb.View):
        return [container]
    return [v for child in container.contents for v in _views(child)]


def _expected_colours(view, keys: list[str]) -> list[tuple[int, int, int]]:
    """The colours of the runs a view shows (its contents name them: ``/<what>/<key>``)."""
    contents = str(view.contents)
    return [
        RunInfo(key, index).colour
        for index, key in enumerate(keys)
        if re.search(rf"/{re.escape(key)}(?=[/'\"\]\s,]|$)", contents)
    ]


def _drawn(image: np.ndarray, colour: tuple[int, int, int]) -> int:
    distance = np.linalg.norm(image.astype(float) - np.array(colour, dtype=float), axis=2)
    return int(np.sum(distance < COLOUR_DISTANCE))


def test_the_paper_job_streamed_every_run_to_the_viewer(paper, viewer):
    """The job's recording arrived in the viewer while it ran: the closed-loop runs' end."""
    state = viewer.state()
    ends = [tl.end for rec in state.recordings for tl in rec.timelines if tl.name == "sim_time"]
    assert ends and max(ends) == round(1.5e9)


def test_a_run_is_in_the_viewer_while_it_runs(viewer):
    """Streaming is per sample batch, not at the end: half-way through a 2 s run the
    viewer already holds the first second (and not yet the rest)."""
    from mpc import LinearMPC
    from reduced_model import AssumedModesModel
    from studies.beam_drawing import ShapedLinearPlant
    from studies.harness import simulate

    rig = RigSpec.paper()
    mpc = LinearMPC(
        AssumedModesModel(rig, 1).discretize(0.01),
        p=30,
        m=3,
        u_min=rig.amplifier.lower,
        u_max=rig.amplifier.upper,
    )
    seen: list[int] = []
    session = RecordingSession(
        None,
        rig,
        sinks=[rr.GrpcSink(viewer.url)],
        recording_id="live-check",
        plan=["reduced/mpc"],
        interval=0.0,
    )
    with session:
        hook = session.live("reduced/mpc")

        def watch(k, partial):
            hook(k, partial)
            if k == 100:  # t = 1 s of 2 s
                session.rec.flush()
                seen.append(_timeline_end(viewer, "live-check", at_least=int(0.9e9)))

        traj = simulate(
            ShapedLinearPlant(AssumedModesModel(rig, 2)),
            mpc,
            [rig.hub.encoder_gain * np.radians(57.0), 0.0],
            2.0,
            0.01,
            shape_interval=0.02,
            on_sample=watch,
        )
        session.add("reduced/mpc", traj)
    assert seen and int(0.9e9) <= seen[0] <= int(1.0e9)
    assert _timeline_end(viewer, "live-check", at_least=int(2.0e9)) == int(2.0e9)


def _timeline_end(viewer, recording_id: str, at_least: int, timeout: float = 20.0) -> int:
    deadline = time.monotonic() + timeout
    end = -1
    while time.monotonic() < deadline:
        for rec in viewer.viewer.get_state().recordings:
            if rec.store_id.endswith(recording_id):
                end = max(
                    (tl.end or 0 for tl in rec.timelines if tl.name == "sim_time"), default=-1
                )
        if end >= at_least:
            return end
        time.sleep(0.05)
    return end


@pytest.fixture(scope="module")
def opened(paper, viewer):
    """The paper job's file, alone in the viewer."""
    viewer.viewer.close("all")
    viewer.open(paper / "paper.rrd")
    return paper


def test_the_viewer_shows_the_blueprint_views(opened, viewer):
    runs = _runs(opened)
    blueprint = recording_blueprint(runs, RigSpec.paper(), set_point=np.radians(57.0))
    expected = {str(v.name) for v in _views(blueprint.root_container)}
    shown = viewer.views()
    assert set(shown) == expected
    assert all(not v.reports for v in shown.values()), {n: v.reports for n, v in shown.items()}
    assert set(viewer.tabs()) == {
        "Manoeuvre: MPC vs PI vs PD",  # the paper job's baselines (issue 21 item 3)
        "Open-loop tests",
        "MPC predictions",
        "Solver",
    }


def test_time_can_be_set_mid_manoeuvre(opened, viewer):
    viewer.set_time(MID)
    active = viewer.state().active_recording
    rec = next(r for r in viewer.state().recordings if r.store_id == active)
    assert rec.current_timeline == "sim_time"
    assert rec.current_time == round(MID * 1e9)


def test_every_view_draws_its_runs_mid_manoeuvre(opened, viewer, tmp_path):
    """In every tab, at t = MID, each view shows the colours of the runs it is about, and
    not those of the others (so the check tells a drawn view from a blank or wrong one)."""
    runs = _runs(opened)
    keys = list(runs)
    blueprint = recording_blueprint(runs, RigSpec.paper(), set_point=np.radians(57.0))
    viewer.set_time(MID)
    missing, stray = [], []
    for tab in blueprint.root_container.contents:
        viewer.show_tab(str(tab.name))
        shown = viewer.views()
        for view in _views(tab):
            name = str(view.name)
            image = viewer.screenshot(shown[name].view_id, tmp_path / f"{len(missing)}.png")
            assert image.shape[0] > 100 and image.shape[1] > 200, name
            assert image.std() > 5.0, f"{name} is blank"
            colours = _expected_colours(view, keys)
            assert colours, f"no run found in the contents of {name}"
            for colour in colours:
                if _drawn(image, colour) < MIN_PIXELS:
                    missing.append((name, colour, _drawn(image, colour)))
            # The control, in plots (one colour per series; beam views draw the films in
            # tints of the run colours): the colours of the other runs are absent.
            if not isinstance(view, rrb.TimeSeriesView):
                continue
            for colour in {RunInfo(k, i).colour for i, k in enumerate(keys)} - set(colours):
                if _drawn(image, colour) >= STRAY_PIXELS:
                    stray.append((name, colour, _drawn(image, colour)))
    assert not missing, missing
    assert not stray, stray


def test_a_study_streams_each_finished_case_to_the_viewer(viewer, tmp_path):
    """`mismatch --connect`: every finished case (its metrics, on the "case" timeline, and
    its time histories, on sim_time) and the study's progress reach the running viewer."""
    from studies.cli import main

    study = tmp_path / "streamed.toml"
    study.write_text(
        'name = "streamed"\nplant = "reduced"\n[manoeuvre]\nduration = 1.5\n'
        '[grid]\n"predictor.n_modes" = [1, 2, 3]\n'
    )
    argv = ["mismatch", str(study), "--out", str(tmp_path), "--workers", "1", "--quiet"]
    assert main([*argv, "--connect", viewer.url, "--no-recording"]) == 0
    state = viewer.state()
    streamed = [
        r for r in state.recordings if any(tl.name == "case" for tl in r.timelines)
    ]
    assert len(streamed) == 1
    ends = {tl.name: tl.end for tl in streamed[0].timelines}
    assert ends["case"] == 3  # one entry per case, in the order they finished
    assert ends["sim_time"] == round(1.5e9)  # the cases' time histories
