"""Model predictive control of the flexible link: ProxSuite linear MPC, estimators, PI."""

from mpc.condensed import CondensedQP, build_condensed_qp
from mpc.controller import LinearMPC, MPCStep
from mpc.errors import MPCError
from mpc.estimator import Estimator, FullStateEstimator, KalmanEstimator
from mpc.pi import PIController, PIStep, hub_dynamics, symmetric_optimum
from mpc.prediction import PredictionMatrices, prediction_matrices
from mpc.problem import MPCProblem

__all__ = [
    "CondensedQP",
    "Estimator",
    "FullStateEstimator",
    "KalmanEstimator",
    "LinearMPC",
    "MPCError",
    "MPCProblem",
    "MPCStep",
    "PIController",
    "PIStep",
    "PredictionMatrices",
    "build_condensed_qp",
    "hub_dynamics",
    "prediction_matrices",
    "symmetric_optimum",
]
