"""Plants: the analytic Euler models of the paper and, behind the same interface, MuJoCo
(the bundled models, your own MJCF, batches, Te-step Jacobians, model fields by name).

Imports ``errors`` only of mjfuzzy's rooms (tests/test_layers.py checks it).
"""

from .arm import ArmParams, ArmPlant
from .base import AnalyticPlant, ParamSchedule, Plant
from .pendulum import PendulumParams, PendulumPlant

__all__ = ["Plant", "AnalyticPlant", "ParamSchedule", "PendulumParams", "PendulumPlant",
           "ArmParams", "ArmPlant"]
