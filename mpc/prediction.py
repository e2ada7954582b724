"""Condensed prediction matrices of a discrete linear model under move blocking.

The model is ``x(k+1) = A x(k) + B u(k)``, ``y(k) = C x(k)``. The decision variables are
the m absolute inputs ``U = [u(k); u(k+1); ...; u(k+m-1)]``; MATLAB's blocking holds the
last one, ``u(k+j) = u(k+m-1)`` for ``m <= j < p``. The predicted outputs
``Y = [y(k+1); ...; y(k+p)]`` are then ``Y = Phi x(k) + Psi U``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mpc.validation import FloatArray, frozen

__all__ = ["PredictionMatrices", "blocking_matrix", "prediction_matrices"]


@dataclass(frozen=True, eq=False)
class PredictionMatrices:
    """Condensed prediction ``Y = Phi x + Psi U`` over p steps with m blocked moves.

    Attributes
    ----------
    Phi : ndarray, shape (p*ny, n)
        Free response: row block i (0-based) is ``C A^(i+1)``.
    Psi : ndarray, shape (p*ny, m*nu)
        Forced response to the m absolute inputs (blocking included).
    Gamma : ndarray, shape (p*ny, p*nu)
        Forced response to p unblocked inputs, ``Y = Phi x + Gamma [u(k); ...; u(k+p-1)]``.
    blocking : ndarray, shape (p*nu, m*nu)
        Maps the m inputs to the p applied inputs: ``Psi = Gamma @ blocking``.
    """

    Phi: FloatArray
    Psi: FloatArray
    Gamma: FloatArray
    blocking: FloatArray


def blocking_matrix(p: int, m: int, nu: int) -> FloatArray:
    """Return the (p*nu, m*nu) 0/1 matrix that holds input m-1 from step m to step p-1.

    Parameters
    ----------
    p, m : int
        Prediction and control horizons (steps), ``1 <= m <= p``.
    nu : int
        Number of inputs.
    """
    T = np.zeros((p * nu, m * nu))
    eye = np.eye(nu)
    for j in range(p):
        i = min(j, m - 1)
        T[j * nu : (j + 1) * nu, i * nu : (i + 1) * nu] = eye
    return T


def prediction_matrices(
    A: FloatArray, B: FloatArray, C: FloatArray, p: int, m: int
) -> PredictionMatrices:
    """Build the condensed prediction matrices once.

    Parameters
    ----------
    A : ndarray, shape (n, n)
    B : ndarray, shape (n, nu)
    C : ndarray, shape (ny, n)
    p, m : int
        Prediction and control horizons (steps), ``1 <= m <= p``.

    Returns
    -------
    PredictionMatrices
    """
    n = A.shape[0]
    nu = B.shape[1]
    ny = C.shape[0]
    Phi = np.zeros((p * ny, n))
    # Markov parameters C A^i B, i = 0..p-1
    markov = np.zeros((p, ny, nu))
    CA = C.copy()
    for i in range(p):
        markov[i] = CA @ B
        CA = CA @ A
        Phi[i * ny : (i + 1) * ny] = CA
    Gamma = np.zeros((p * ny, p * nu))
    for i in range(p):  # output y(k+i+1)
        for j in range(i + 1):  # input u(k+j)
            Gamma[i * ny : (i + 1) * ny, j * nu : (j + 1) * nu] = markov[i - j]
    T = blocking_matrix(p, m, nu)
    Psi = Gamma @ T
    return PredictionMatrices(frozen(Phi), frozen(Psi), frozen(Gamma), frozen(T))
