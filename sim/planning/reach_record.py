"""The JSON document of a target plan (`larynx-sim reach`): mm and deg, the same bytes for
the same seed (timings apart)."""

from __future__ import annotations

import math

from larynx_sim.models.endoscope.configuration_space import COMPONENTS
from larynx_sim.models.files.provenance import versions
from larynx_sim.sim.planning.reach import CLEARANCE_CAP, WEIGHTS, best_motor_turns


def _round(value: float, digits: int = 6) -> float:
    return round(float(value), digits)


def _best_record(result, body, design) -> dict | None:
    best = result.best
    if best is None:
        return None
    return {"q": {c.key: _round(v * c.to_edge) for c, v in zip(COMPONENTS, best.q)},
            "score": _round(best.score), "clearance_mm": _round(best.clearance * 1e3),
            "beam_angle_deg": _round(math.degrees(best.beam_angle), 4),
            "spot_off_centre_deg": _round(math.degrees(best.off_centre), 4),
            "spot_mm": [_round(v * 1e3) for v in best.spot], "spot_face": best.face,
            "motor_turns": best_motor_turns(best.q, design, body.box)}


def reach_document(plan, anatomy, params, design) -> dict:
    """The JSON document (mm / deg; timings apart, same seed, same bytes)."""
    area = plan.target.area(anatomy.scored)
    instruments = []
    for result in plan.results:
        body = plan.bodies[result.instrument.body]
        instruments.append({
            "instrument": result.instrument.name, "body": result.instrument.body,
            "beam_offset_deg": _round(result.instrument.offset_deg, 9),
            "beam_cone_deg": _round(math.degrees(design.beam_cone(result.instrument.name)), 6),
            "reachable": result.reachable, "fraction_seen": _round(result.fraction_seen),
            "fraction_lased": _round(result.fraction_lased),
            "area_seen_mm2": _round(result.fraction_seen * area * 1e6),
            "configurations": result.counts, "best": _best_record(result, body, design)})
    return {
        "anatomy": anatomy.name, "source": anatomy.source,
        "target": {**plan.target.spec, "faces": int(len(plan.target.faces)), "area_mm2": _round(area * 1e6)},
        "rule": "strict: valid under the strict protocol, and the camera of the configuration that lases the "
                "spot sees it",
        "parameters": {"configs": params.configs, "rays_per_config": params.rays, "seed": params.seed,
                       "laser_range_mm": _round(params.laser_range * 1e3, 9), "refine_starts": params.starts,
                       "refine_evaluations": params.evaluations, "design": design.to_toml_tables()},
        "score": {"weights": dict(WEIGHTS), "clearance_cap_mm": CLEARANCE_CAP * 1e3},
        "instruments": instruments,
        "versions": versions(),
        "timings_s": {r.instrument.name: {k: _round(v, 3) for k, v in r.timings.items()} for r in plan.results}
                     | {f"{name}_scene": _round(body.scene_s + body.sampling_s, 3)
                        for name, body in plan.bodies.items()},
    }
