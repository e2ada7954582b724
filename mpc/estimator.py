"""State estimators for the MPC: a steady-state Kalman filter with disturbance
integrators (MATLAB's default estimator) and full-state feedback as an ideal case.

Both follow one small protocol: ``correct(y)`` returns the filtered estimate
``x_hat(k|k)`` of the estimator's *prediction model* state, ``coast()`` returns it when
y(k) is not to be used (``x_hat(k|k) = x_hat(k|k-1)``), ``predict(u)`` advances the
estimate with the input applied at step k, and ``A``, ``B``, ``C`` are the matrices of
that prediction model (the plant model augmented with disturbance states for the Kalman
filter), which the MPC uses for its predictions.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Literal, Protocol, runtime_checkable

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from mpc.defaults import (
    KF_INPUT_DISTURBANCE_NOISE,
    KF_INPUT_NOISE,
    KF_MEASUREMENT_NOISE,
    KF_OUTPUT_DISTURBANCE_NOISE,
    KF_STATE_NOISE_STD,
)
from mpc.errors import MPCError
from mpc.validation import FloatArray, as_matrix, as_vector, frozen

__all__ = ["Estimator", "FullStateEstimator", "KalmanEstimator", "read_model"]


@runtime_checkable
class Estimator(Protocol):
    """What :class:`mpc.LinearMPC` needs from a state estimator."""

    A: FloatArray  #: (n_x, n_x) prediction-model state matrix
    B: FloatArray  #: (n_x, nu) prediction-model input matrix, V -> state
    C: FloatArray  #: (ny, n_x) prediction-model output matrix, state -> V
    state_names: tuple[str, ...]

    def reset(self, x0: ArrayLike | None = None) -> None:
        """Restart from ``x0`` (default zero), shape (n_x,)."""

    def correct(self, y_measured: FloatArray) -> FloatArray:
        """Measurement update with y(k), shape (ny,) V; return x_hat(k|k), shape (n_x,)."""

    def coast(self) -> FloatArray:
        """No measurement update at step k: return x_hat(k|k) = x_hat(k|k-1), shape (n_x,)."""

    def predict(self, u: FloatArray) -> None:
        """Time update with the input u(k), shape (nu,) V, applied over [k, k+1)."""


def read_model(model: object) -> tuple[FloatArray, FloatArray, FloatArray, float, tuple[str, ...]]:
    """Return ``(A, B, C, Ts, state_names)`` of a discrete model, validated.

    Parameters
    ----------
    model : object
        Anything with attributes ``A`` (n, n), ``B`` (n, nu), ``C`` (ny, n), ``D`` (ny, nu)
        and ``Ts`` (s, > 0), e.g. ``reduced_model.DiscreteModel``. ``D`` must be zero: the
        controller computes u(k) from y(k), so a direct feedthrough would be an algebraic
        loop (MATLAB's MPC Toolbox makes the same requirement).

    Raises
    ------
    MPCError
        Naming ``model`` if an attribute is missing, the shapes disagree, ``Ts`` is not a
        positive sampling time (a continuous model) or ``D`` is not zero.
    """
    for attr in ("A", "B", "C", "Ts"):
        if not hasattr(model, attr):
            raise MPCError(
                f"model: needs attribute {attr!r} (a discrete model with A, B, C, D, Ts)"
            )
    Ts_raw = model.Ts  # type: ignore[attr-defined]
    try:
        Ts = float(Ts_raw)
    except (TypeError, ValueError) as exc:
        raise MPCError(f"model: Ts must be a positive sampling time in s, got {Ts_raw!r}") from exc
    if not np.isfinite(Ts) or Ts <= 0.0:
        raise MPCError(f"model: not a discrete model, Ts must be > 0 s, got {Ts_raw!r}")
    A = as_matrix("model.A", model.A, (None, None))  # type: ignore[attr-defined]
    n = A.shape[0]
    if A.shape != (n, n):
        raise MPCError(f"model.A: expected a square matrix, got {A.shape}")
    B = as_matrix("model.B", model.B, (n, None))  # type: ignore[attr-defined]
    C = as_matrix("model.C", model.C, (None, n))  # type: ignore[attr-defined]
    D_raw = getattr(model, "D", None)
    if D_raw is not None:
        D = as_matrix("model.D", D_raw, (C.shape[0], B.shape[1]))
        if np.any(D != 0.0):
            raise MPCError("model.D: must be zero (no direct feedthrough from u(k) to y(k))")
    names = getattr(model, "state_names", None)
    if names is None or len(names) != n:
        names = tuple(f"x{i}" for i in range(n))
    return frozen(A), frozen(B), frozen(C), Ts, tuple(str(s) for s in names)


def _observable_at_one(A: FloatArray, C: FloatArray) -> bool:
    """PBH test at z = 1: rank [I - A; C] == n (tolerance relative to the norms)."""
    n = A.shape[0]
    M = np.vstack([np.eye(n) - A, C])
    s = np.linalg.svd(M, compute_uv=False)
    return bool(s[-1] > 1e-9 * max(1.0, s[0]))


class KalmanEstimator:
    """Steady-state Kalman filter on the model augmented with disturbance integrators.

    The prediction model is ``x_a = [x; d_out; d_in]`` with

    ``x(k+1) = A x + B u + B[:, in] d_in``, ``d(k+1) = d(k) + w_d``,
    ``y = C x + E_out d_out + v``,

    i.e. integrated white noise added to the chosen measured outputs (MATLAB's default
    output disturbance model) and optionally to chosen inputs. With as many integrators
    as the plant's integrating modes need (see Notes) a constant model error leaves no
    steady-state offset.

    Parameters
    ----------
    model : object
        Discrete model with ``A`` (n, n), ``B`` (n, nu), ``C`` (ny, n), ``D`` = 0, ``Ts`` (s).
    measurement_noise_std : float or array_like, shape (ny,), optional
        Standard deviation of the measurement noise v, V. Default
        :data:`mpc.defaults.KF_MEASUREMENT_NOISE` output scales.
    input_noise_std : float or array_like, shape (nu,), optional
        Standard deviation of white noise added to each input (process noise ``B w_u``), V.
        Default :data:`mpc.defaults.KF_INPUT_NOISE` input scales.
    output_disturbance_noise_std : float or array_like, shape (ny,), optional
        Standard deviation of the white noise driving the output integrators, V per sample
        (entries of outputs without an integrator are unused). Default
        :data:`mpc.defaults.KF_OUTPUT_DISTURBANCE_NOISE` output scales.
    input_disturbance_noise_std : float or array_like, shape (nu,), optional
        The same for the input integrators, V per sample. Default
        :data:`mpc.defaults.KF_INPUT_DISTURBANCE_NOISE` input scales.
    state_noise_std : float, optional
        Small white noise on every model state (state units), which keeps the Riccati
        equation well posed. Default :data:`mpc.defaults.KF_STATE_NOISE_STD`.
    output_disturbances : "auto" or sequence of int, optional
        Outputs that get an integrator. ``"auto"`` (default, MATLAB's rule): every output in
        order, skipping one whose integrator would make the augmented model unobservable.
        On the flexible-link model the v_theta integrator is skipped (the hub angle is
        itself an integrator seen only through v_theta); v_oc gets one.
    input_disturbances : "auto" or sequence of int, optional
        Inputs that get an integrated input disturbance. ``"auto"`` (default) adds them, in
        input order, until there are as many disturbances as outputs (n_d = n_y, the
        offset-free condition), each only if the model stays observable. On the
        flexible-link model this puts one on v_m: a constant torque or amplifier offset on
        the hub. MATLAB's default stops at the output integrators and would leave a hub
        angle offset under such a bias; ``()`` reproduces it.
    input_scale, output_scale : array_like, optional
        Scale factors of the default noise levels, V.
    measurement_matrix : array_like, shape (ny, n), optional
        What the sensors read, ``y_measured = measurement_matrix x``, when it differs from
        the model's ``C`` (the outputs a controller predicts and weighs): e.g. a sensor
        behind a high-pass whose filter state is a model state. The filter's gain is that
        of this measurement; ``C`` (augmented as usual) stays the prediction model's.
        Default ``C``.

    Notes
    -----
    Offset-free tracking needs the augmented model to be observable with n_d = n_y
    disturbances (Pannocchia and Rawlings 2003); then at a closed-loop steady state the
    innovation vanishes and the predicted outputs equal the measured ones. For model errors
    that leave the steady-state motor voltage at zero (stiffness, damping, inertia) the
    hub integrator alone already removes the hub-angle offset; a constant input bias needs
    the v_m input integrator.

    The gain is that of the "current" filter: ``x_hat(k|k) = x_hat(k|k-1) + M (y - C
    x_hat(k|k-1))`` with ``M = P C^T (C P C^T + R)^-1`` and P from
    :func:`scipy.linalg.solve_discrete_are`.
    """

    def __init__(
        self,
        model: object,
        *,
        measurement_noise_std: ArrayLike | None = None,
        input_noise_std: ArrayLike | None = None,
        output_disturbance_noise_std: ArrayLike | None = None,
        input_disturbance_noise_std: ArrayLike | None = None,
        state_noise_std: float | None = None,
        output_disturbances: Literal["auto"] | Sequence[int] = "auto",
        input_disturbances: Literal["auto"] | Sequence[int] = "auto",
        input_scale: ArrayLike | None = None,
        output_scale: ArrayLike | None = None,
        measurement_matrix: ArrayLike | None = None,
    ) -> None:
        A, B, C, Ts, names = read_model(model)
        n, nu, ny = A.shape[0], B.shape[1], C.shape[0]
        # What the sensors read, when it differs from the outputs the controller weighs
        # (a sensor behind a high-pass: the filter reads the filtered output).
        Cf = C if measurement_matrix is None else as_matrix(
            "measurement_matrix", measurement_matrix, (ny, n)
        )
        self.Ts = Ts
        su = as_vector(
            "input_scale", 1.0 if input_scale is None else input_scale, nu, positive=True
        )
        sy = as_vector(
            "output_scale", 1.0 if output_scale is None else output_scale, ny, positive=True
        )

        def std(
            name: str,
            value: ArrayLike | None,
            default: FloatArray,
            size: int,
            *,
            nonnegative: bool = False,
            positive: bool = False,
        ) -> FloatArray:
            return as_vector(
                name,
                default if value is None else value,
                size,
                nonnegative=nonnegative,
                positive=positive,
            )

        sig_y = std(
            "measurement_noise_std",
            measurement_noise_std,
            KF_MEASUREMENT_NOISE * sy,
            ny,
            positive=True,
        )
        sig_u = std("input_noise_std", input_noise_std, KF_INPUT_NOISE * su, nu, nonnegative=True)
        sig_do = std(
            "output_disturbance_noise_std",
            output_disturbance_noise_std,
            KF_OUTPUT_DISTURBANCE_NOISE * sy,
            ny,
            positive=True,
        )
        sig_di = std(
            "input_disturbance_noise_std",
            input_disturbance_noise_std,
            KF_INPUT_DISTURBANCE_NOISE * su,
            nu,
            positive=True,
        )
        sig_x = as_vector(
            "state_noise_std",
            KF_STATE_NOISE_STD if state_noise_std is None else state_noise_std,
            1,
            nonnegative=True,
        )[0]
        for name, value in (
            ("output_disturbances", output_disturbances),
            ("input_disturbances", input_disturbances),
        ):
            if isinstance(value, str) and value != "auto":
                raise MPCError(f"{name}: expected 'auto' or a sequence of indices, got {value!r}")
        in_idx = (
            []
            if input_disturbances == "auto"
            else _indices("input_disturbances", input_disturbances, nu)
        )
        if output_disturbances == "auto":
            # MATLAB's rule: an integrator on every output, in order, unless it makes the
            # augmented model unobservable
            out_idx: list[int] = []
            for j in range(ny):
                trial = [*out_idx, j]
                if _observable_at_one(*_augmented(A, B, Cf, trial, in_idx)):
                    out_idx = trial
        else:
            out_idx = _indices("output_disturbances", output_disturbances, ny)
        if input_disturbances == "auto":
            # fill up to ny disturbances (the offset-free condition n_d = n_y) with input
            # integrators, in input order, while the augmented model stays observable
            for i in range(nu):
                if len(out_idx) + len(in_idx) >= ny:
                    break
                trial = [*in_idx, i]
                if _observable_at_one(*_augmented(A, B, Cf, out_idx, trial)):
                    in_idx = trial
        Aa, Ca = _augmented(A, B, Cf, out_idx, in_idx)
        na = Aa.shape[0]
        if not _observable_at_one(Aa, Ca):
            raise MPCError(
                "output_disturbances: the augmented model is unobservable at z = 1 "
                f"(outputs {out_idx}, inputs {in_idx}); drop an integrator"
            )
        Ba = np.vstack([B, np.zeros((na - n, nu))])
        Q = np.zeros((na, na))
        Q[:n, :n] = B @ np.diag(sig_u**2) @ B.T + sig_x**2 * np.eye(n)
        sig_d = np.concatenate([sig_do[out_idx], sig_di[in_idx]])
        Q[n:, n:] = np.diag(sig_d**2)
        R = np.diag(sig_y**2)
        try:
            P = scipy.linalg.solve_discrete_are(Aa.T, Ca.T, Q, R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise MPCError(
                f"model: the Kalman filter Riccati equation has no solution ({exc})"
            ) from exc
        S = Ca @ P @ Ca.T + R
        M = np.linalg.solve(S, Ca @ P).T  # P C^T S^-1, S symmetric
        Cf_a = Ca
        self.A = frozen(Aa)
        self.B = frozen(Ba)
        if measurement_matrix is not None:  # the prediction model's outputs stay C's
            Ca = _augmented(A, B, C, out_idx, in_idx)[1]
        self.C = frozen(Ca)
        #: (ny, n_a) what the filter reads, ``y = measurement_matrix x_a`` (C by default)
        self.measurement_matrix = frozen(Cf_a)
        self.gain = frozen(np.asarray(M, dtype=float))  #: (n_a, ny) filter gain M
        self.P = frozen(np.asarray(P, dtype=float))  #: (n_a, n_a) steady-state prior covariance
        self.output_disturbances = tuple(out_idx)
        self.input_disturbances = tuple(in_idx)
        self.state_names = (
            names + tuple(f"d_out[{j}]" for j in out_idx) + tuple(f"d_in[{j}]" for j in in_idx)
        )
        self.n_model_states = n
        # hot-loop buffers: x_hat(k|k) = F x_hat(k|k-1) + M y
        self._F = frozen(np.eye(na) - M @ Cf_a)
        self._prior = np.zeros(na)
        self._post = np.zeros(na)
        self._tmp = np.zeros(na)

    def reset(self, x0: ArrayLike | None = None) -> None:
        """Restart the prior estimate x_hat(0|-1) at ``x0`` (shape (n_a,) or (n,)), default 0."""
        self._prior[:] = 0.0
        if x0 is not None:
            x = np.asarray(x0, dtype=float).ravel()
            sizes = (self.n_model_states, self.A.shape[0])
            if x.shape[0] not in sizes or not np.all(np.isfinite(x)):
                raise MPCError(
                    f"x0: expected {self.n_model_states} or {self.A.shape[0]} finite values, "
                    f"got shape {np.shape(x0)}"
                )
            self._prior[: x.shape[0]] = x
        self._post[:] = self._prior

    def correct(self, y_measured: FloatArray) -> FloatArray:
        """Measurement update; ``y_measured`` shape (ny,) V, checked by the caller.

        Returns the internal buffer x_hat(k|k), shape (n_a,); copy it to keep it.
        """
        np.dot(self._F, self._prior, out=self._post)
        np.dot(self.gain, y_measured, out=self._tmp)
        self._post += self._tmp
        return self._post

    def coast(self) -> FloatArray:
        """No measurement update: x_hat(k|k) = x_hat(k|k-1) (the internal buffer)."""
        self._post[:] = self._prior
        return self._post

    @property
    def prior(self) -> FloatArray:
        """Copy of the predicted estimate x_hat(k|k-1), shape (n_a,)."""
        return self._prior.copy()

    def predict(self, u: FloatArray) -> None:
        """Time update x_hat(k+1|k) = A x_hat(k|k) + B u(k); ``u`` shape (nu,) V."""
        np.dot(self.A, self._post, out=self._prior)
        np.dot(self.B, u, out=self._tmp)
        self._prior += self._tmp


class FullStateEstimator:
    """Ideal estimator: reads the true state from a callable (full-state feedback).

    Parameters
    ----------
    model : object
        Discrete model whose state the callable returns (A (n, n), B, C, D = 0, Ts).
    measure_state : callable () -> array_like, shape (n,)
        Returns the current true state x(k) in the model's coordinates.
    output_disturbance : bool, optional
        If True (default False), also estimate an output disturbance ``d = y - C x`` held
        over the horizon (dead-beat), which makes tracking offset-free when the model
        used for prediction is not the plant.
    """

    def __init__(
        self,
        model: object,
        measure_state: Callable[[], ArrayLike],
        *,
        output_disturbance: bool = False,
    ) -> None:
        A, B, C, Ts, names = read_model(model)
        if not callable(measure_state):
            raise MPCError("measure_state: expected a callable returning the state, shape (n,)")
        n, nu, ny = A.shape[0], B.shape[1], C.shape[0]
        self.Ts = Ts
        self.n_model_states = n
        self._measure = measure_state
        self._dist = bool(output_disturbance)
        if self._dist:
            self.A = frozen(np.block([[A, np.zeros((n, ny))], [np.zeros((ny, n)), np.eye(ny)]]))
            self.B = frozen(np.vstack([B, np.zeros((ny, nu))]))
            self.C = frozen(np.hstack([C, np.eye(ny)]))
            self.state_names = names + tuple(f"d_out[{j}]" for j in range(ny))
        else:
            self.A, self.B, self.C, self.state_names = A, B, C, names
        self._C_model = C
        self._post = np.zeros(self.A.shape[0])

    def reset(self, x0: ArrayLike | None = None) -> None:
        """Nothing to reset; the state is read from the plant each step."""
        self._post[:] = 0.0

    def correct(self, y_measured: FloatArray) -> FloatArray:
        """Return the true state read from ``measure_state`` (and y - C x if enabled)."""
        n = self.n_model_states
        x = np.asarray(self._measure(), dtype=float).ravel()
        if x.shape != (n,) or not np.all(np.isfinite(x)):
            raise MPCError(f"measure_state: expected {n} finite values, got shape {x.shape}")
        self._post[:n] = x
        if self._dist:
            self._post[n:] = y_measured - self._C_model @ x
        return self._post

    def coast(self) -> FloatArray:
        """The true state without y(k): the output disturbance estimate is held."""
        n = self.n_model_states
        x = np.asarray(self._measure(), dtype=float).ravel()
        if x.shape != (n,) or not np.all(np.isfinite(x)):
            raise MPCError(f"measure_state: expected {n} finite values, got shape {x.shape}")
        self._post[:n] = x
        return self._post

    def predict(self, u: FloatArray) -> None:
        """Nothing to do: the next state is read from the plant."""


def _augmented(
    A: FloatArray, B: FloatArray, C: FloatArray, out_idx: Sequence[int], in_idx: Sequence[int]
) -> tuple[FloatArray, FloatArray]:
    """A and C of ``[x; d_out; d_in]``: output integrators on ``out_idx``, input on ``in_idx``."""
    n, ny = A.shape[0], C.shape[0]
    ko, ki = len(out_idx), len(in_idx)
    na = n + ko + ki
    Aa = np.eye(na)
    Aa[:n, :n] = A
    Aa[:n, n + ko :] = B[:, list(in_idx)]
    Ca = np.zeros((ny, na))
    Ca[:, :n] = C
    for col, j in enumerate(out_idx):
        Ca[j, n + col] = 1.0
    return Aa, Ca


def _indices(name: str, value: Sequence[int], size: int) -> list[int]:
    try:
        idx = [int(i) for i in value]
    except (TypeError, ValueError) as exc:
        raise MPCError(f"{name}: expected a sequence of indices, got {value!r}") from exc
    if any(i < 0 or i >= size for i in idx) or len(set(idx)) != len(idx):
        raise MPCError(f"{name}: indices must be distinct and in [0, {size}), got {idx}")
    return sorted(idx)
