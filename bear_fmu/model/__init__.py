"""The pure physics of BEAR: building spec -> RC network -> state space -> discrete model (numpy/scipy only)."""

from .building import BuildingSpec, Zone
from .discretize import DiscreteStateSpace, zoh
from .dynamics import BuildingModel
from .step import Step
from .stepvector import StepLayout
from .network import RCNetwork, build_network
from .occupancy import sensible_heat, sensible_heat_nonlinear
from .settings import ModelSettings
from .statespace import StateSpace, build_statespace

__all__ = [
    "BuildingModel", "BuildingSpec", "DiscreteStateSpace", "ModelSettings", "RCNetwork",
    "StateSpace", "Step", "StepLayout", "Zone", "build_network", "build_statespace", "sensible_heat",
    "sensible_heat_nonlinear", "zoh",
]
