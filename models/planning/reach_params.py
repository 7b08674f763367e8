"""Knobs and constants of target planning (sim.planning.reach), apart from the planner so that
the command line can name them without importing MuJoCo."""

from __future__ import annotations

from dataclasses import dataclass
import math

from larynx_sim.models.errors import ParameterError
from larynx_sim.models.run_limits import SEED_END

DEFAULT_INSTRUMENTS = ("traditional", "angled:30", "steerable")
WEIGHTS = {"clearance": 0.4, "beam_incidence": 0.35, "centring": 0.25}
CLEARANCE_CAP = 2.0e-3  # [m] clearance beyond which the score gains nothing
ON_SURFACE_TOLERANCE = 1.0e-3  # [m] farthest a target point may lie from the scored surface
MAX_RADIUS = 20.0e-3  # [m] a lesion larger than this is not one target (the larynx spans ~50 mm)
FOCUS_SIGMAS = (0.08, 0.04, 0.02, 0.01)  # normalised box, one per round
FOCUS_ROUNDS = len(FOCUS_SIGMAS)
FOCUS_SEEDS = 8  # configurations drawn around per round
LIMITS = {"configs": (50, 20_000), "rays": (1, 2_000), "starts": (0, 16), "evaluations": (10, 2_000)}
FLAGS = {"configs": "--configs", "rays": "--rays", "starts": "--refine-starts", "evaluations": "--refine-evaluations"}


@dataclass(frozen=True)
class ReachParams:
    """Knobs of a reach run: configurations sampled per instrument body, rays per
    configuration for the fraction, seed, laser range [m], refinement starts and
    objective evaluations per start."""

    configs: int = 1_000
    rays: int = 200
    seed: int = 0
    laser_range: float = 3e-3
    starts: int = 3
    evaluations: int = 120

    def __post_init__(self) -> None:
        for name, (low, high) in LIMITS.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise ParameterError(f"{FLAGS[name]} {value!r} is not allowed: must be an integer in [{low}, {high}]")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or not 0 <= self.seed < SEED_END:
            raise ParameterError(f"--seed {self.seed!r} is not allowed: must be an integer in [0, 2^32)")
        if not (math.isfinite(self.laser_range) and 0.0 < self.laser_range <= 0.1):
            raise ParameterError(f"--laser-range-mm {self.laser_range * 1e3:g} is not allowed: must be in (0, 100]")
