"""Plants: the analytic Euler models of the paper (and, behind the same interface, MuJoCo)."""

from .arm import ArmParams, ArmPlant
from .base import AnalyticPlant, ParamSchedule, Plant
from .pendulum import PendulumParams, PendulumPlant

__all__ = ["Plant", "AnalyticPlant", "ParamSchedule", "PendulumParams", "PendulumPlant",
           "ArmParams", "ArmPlant"]
