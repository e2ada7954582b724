"""Rerun recordings of closed-loop runs: time series, the deforming beam, MPC predictions.

:func:`write_recording` turns named :class:`~studies.trajectory.Trajectory` runs into one
``.rrd`` file with a blueprint (``rerun results/paper/paper.rrd``); :class:`RecordingSession`
writes the same recording while the runs are computed, and streams it to a viewer
(``spawn``, ``connect``); :class:`StudyStream` streams a mismatch study's cases as they
finish. Everything is sent in columns (``send_columns``), one call per entity and run (or
per piece of a live run), never one call per sample.

The blueprint (``_layout``) has one tab per question: the manoeuvre (MPC vs PI, one column
per plant), the open-loop tests, the MPC's predictions, the solver. It is designed for a
1600 x 1000 window.

Entity layout (``<run>`` is the run's key, e.g. ``fem/mpc``; quantity first, then run):

==============================================  ==========  ================================
entity                                          unit        logged at
==============================================  ==========  ================================
``/theta/<run>``, ``/theta/set_point``          deg         plant record ``time``
``/tip_deflection/<run>``                       mm          plant record ``time``
``/v_m/<run>``, ``/v_p/<run>``                  V           plant record ``time`` (applied)
``/v_oc/<run>``                                 V           plant record ``time``
``/qp_solve_time/<run>``                        us          controller ``sample_time``
``/controller_step_time/<run>``                 us          controller ``sample_time``
``/qp_iterations/<run>``                        count       controller ``sample_time``
``/beam/hub``, ``/beam/set_point``              m           static
``/beam/<run>``                                 rotation    plant record ``time`` (theta)
``/beam/<run>/rigid``                           m           time 0 (hub frame)
``/beam/<run>/deformed``                        scale       static: ``[1, deflection scale]``
``/beam/<run>/deformed/centre_line``            m           ``shape_time`` (``time`` without)
``/beam/<run>/deformed/actuator``, ``sensor``   m           ``shape_time``
``/beam/<run>/deformed/tip``                    m           ``shape_time`` (``time`` without)
``/prediction/<ch>/<run>/predicted``            (s, unit)   ``sample_time``
``/prediction/<ch>/<run>/now``                  (s, unit)   ``sample_time``
``/prediction/<ch>/<run>/plant``, ``/axes/*``   (s, unit)   static (the whole run)
``/prediction_error/<ch>/<run>/j<j>``           unit        ``sample_time + j Ts``, j = 1, p
``/events/<run>``                               text        last ``time`` (runs that failed)
==============================================  ==========  ================================

``<ch>`` is ``theta`` (deg) or ``v_oc`` (V). All temporal data is on the ``sim_time``
timeline (a duration, s, stored as integer ns: ``round(t * 1e9)``). Scalars are in the
display units above.

**Beam.** Each run's beam is drawn in the hub frame (x along the undeformed beam from the
hub axis, y the deflection) under its hub rotation ``R(theta(t))``, and ``/beam`` mirrors
y (``Transform3D`` scale ``[1, -1, 1]``) because Rerun's 2-D views draw y downwards. The
deflection is magnified by a static scale of the hub-frame y axis alone (the view's name
states it), so the rigid-body motion and the axial shortening stay true. The centre line
is the trajectory's ``beam_shapes`` (the FEM's, or the reduced plant's modal shape, see
:class:`studies.beam_drawing.ShapedLinearPlant`) and the tip marker is its last point at
the same times; a run without shapes is drawn as the chord from the root to its tip
``(x_tip, w(L))``, with ``x_tip`` the FEM's ``tip_x`` signal when there is one (the exact
beam shortens as it bends) and ``r + L`` otherwise. The films are drawn along the centre
line between their arc positions (the sensor as the wider band under the actuator). A run
that ends before the recording's longest run is cleared from the beam view one sample
after its end.

**Predictions.** A prediction view is a plot drawn in a 2-D view (``_plot2d``): at each
``sample_time`` t_k the ``predicted`` strip holds the MPC's points ``(t_k + j Ts,
yhat_j)``, j = 1..p (theta from ``v_theta / hub.encoder_gain``), drawn over the thin static
``plant`` strip, the plant's whole record, with a vertical line at t_k; scrubbing shows each
prediction against what the plant then did. ``/prediction_error`` holds, at each target
time, the prediction made 1 and p steps before minus the plant's value.

Colours: closed-loop runs by controller (MPC blue, PI orange; lighter on the reduced
process), open-loop tests by plant (FEM red, reduced blue, the FEM drawn wider).
"""

from studies.recording._checks import probe_viewer
from studies.recording._fit import fit_plot, nice_scale, nice_ticks
from studies.recording._layout import REFERENCE_WINDOW
from studies.recording._runs import RunInfo
from studies.recording._writer import SERIES, SIM_TIME, SeriesSpec
from studies.recording.session import (
    RecordingSession,
    recording_blueprint,
    viewer_sinks,
    write_recording,
)
from studies.recording.study_stream import StudyStream

__all__ = [
    "REFERENCE_WINDOW",
    "SERIES",
    "SIM_TIME",
    "RecordingSession",
    "RunInfo",
    "SeriesSpec",
    "StudyStream",
    "fit_plot",
    "nice_scale",
    "nice_ticks",
    "probe_viewer",
    "recording_blueprint",
    "viewer_sinks",
    "write_recording",
]
