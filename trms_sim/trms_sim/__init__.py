"""trms_sim: the nonlinear TRMS model, its parameters and effects, and fixed-step simulation.

This package imports no rclpy; the simulator node lives in :mod:`trms_sim.nodes`.
"""

from .effects import EFFECTS, Effect, build_effects, register_effect
from .errors import ParameterFileError, SimulationInputError, TrmsSimError
from .integrate import BatchTrajectory, Trajectory, advance, advance_batch, simulate, simulate_batch
from .model import (
    INPUT_NAMES,
    N_STATES,
    STATE_NAMES,
    U_LIMIT_V,
    clip_voltage,
    equilibrium_pitch_locked_yaw,
    make_derivative,
    rhs,
)
from .params import (
    PARAMETER_UNITS,
    ModelConfig,
    ModelParams,
    default_params,
    default_params_path,
    dump_config,
    load_config,
    load_params,
)

__all__ = [
    "EFFECTS", "Effect", "build_effects", "register_effect",
    "ParameterFileError", "SimulationInputError", "TrmsSimError",
    "BatchTrajectory", "Trajectory", "advance", "advance_batch", "simulate", "simulate_batch",
    "INPUT_NAMES", "N_STATES", "STATE_NAMES", "U_LIMIT_V", "clip_voltage",
    "equilibrium_pitch_locked_yaw", "make_derivative", "rhs",
    "PARAMETER_UNITS", "ModelConfig", "ModelParams", "default_params", "default_params_path",
    "dump_config", "load_config", "load_params",
]
