"""Valid configurations of a built scene: the plain RRT (sim.coverage.rrt) with the protocol's
validity test (sim.coverage.validity), from the scene's start configuration."""

from __future__ import annotations

from typing import Callable

from larynx_sim.sim.coverage.rrt import SampledConfigurations, normalized_start, sample_rrt
from larynx_sim.sim.coverage.validity import Validity

PROTOCOLS = ("paper", "strict")


def sample_configurations(built, n_configs: int, seed: int, protocol: str = "strict", step: float = 0.06,
                          max_attempts: int | None = None,
                          progress: Callable[[int], None] | None = None) -> SampledConfigurations:
    """`n_configs` valid configurations of `built` under `protocol` ("paper" or
    "strict"); same seed, same configurations."""
    if protocol not in PROTOCOLS:
        from larynx_sim.models.errors import ParameterError

        raise ParameterError(f"protocol {protocol!r} is not allowed: one of {', '.join(PROTOCOLS)}")
    box = built.configurator.box
    return sample_rrt(Validity.for_scene(built, protocol), box, normalized_start(box, built.start_configuration),
                      n_configs, seed=seed, step=step, max_attempts=max_attempts, progress=progress)
