"""Which instrument comes out of the channel: the steerable sheath, the straight
(traditional) bare fiber, or an angled-tip (side-firing) fiber.

An angled fiber is the traditional fiber's body whose beam leaves at `beam_offset` [rad]
from the tip's +z axis, toward the tip frame's +x (the lab code's `laserOffsetAngle`:
beam direction [sin a, 0, cos a] in the tip frame). It is named "angled:<deg>".
"""

from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

from larynx_sim.models.errors import ParameterError

BODIES = ("steerable", "traditional")
ANGLED_PREFIX = "angled:"
MAX_ANGLE_DEG = 90.0
INSTRUMENT_HELP = "steerable, traditional (straight bare fiber) or angled:DEG (side-firing fiber, 0 < DEG <= 90)"


@dataclass(frozen=True)
class Instrument:
    """An instrument choice: canonical `name`, the MuJoCo `body` it uses and its beam's
    angle `beam_offset` [rad] from the tip's +z axis."""

    name: str
    body: str
    beam_offset: float = 0.0

    @property
    def beam_axis(self) -> np.ndarray:
        """(3,) unit beam direction in the tip frame: [sin a, 0, cos a]."""
        return np.array([math.sin(self.beam_offset), 0.0, math.cos(self.beam_offset)])

    @property
    def slug(self) -> str:
        """File-name safe name: "steerable", "traditional", "angled30", "angled22.5"."""
        return self.name.replace(":", "")

    @property
    def is_angled(self) -> bool:
        """True for an angled-tip fiber."""
        return self.name.startswith(ANGLED_PREFIX)

    @property
    def offset_deg(self) -> float:
        """beam_offset in degrees (for tables and sorting)."""
        return math.degrees(self.beam_offset)


def check_beam_axis(beam_axis) -> np.ndarray:
    """The beam axis as a (3,) float array, as given; ParameterError unless it is a finite
    unit vector (to 1e-6)."""
    try:
        axis = np.asarray(beam_axis, dtype=float)
    except (TypeError, ValueError):
        axis = np.full(1, math.nan)
    norm = float(np.linalg.norm(axis)) if axis.shape == (3,) else math.nan
    if not (math.isfinite(norm) and abs(norm - 1.0) <= 1e-6):
        raise ParameterError(f"beam_axis {np.asarray(beam_axis).tolist()!r} is not allowed: must be a finite "
                             "(3,) unit vector in the fiber tip's frame")
    return axis


def axis_rotation(axis) -> np.ndarray:
    """(3, 3) minimal rotation taking +z onto the unit vector `axis` (Rodrigues); for
    [sin a, 0, cos a] it is the turn by a about y, so `tip_rotation @ axis_rotation(beam_axis)`
    is the beam's frame in the world. ParameterError on a bad axis (check_beam_axis)."""
    axis = check_beam_axis(axis)
    v = np.cross([0.0, 0.0, 1.0], axis)
    c = float(axis[2])
    if c <= -1.0 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])  # half turn about x
    vx = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])
    return np.eye(3) + vx + vx @ vx / (1.0 + c)


STEERABLE = Instrument("steerable", "steerable")
TRADITIONAL = Instrument("traditional", "traditional")


def _angle_text(deg: float) -> str:
    """Shortest text of `deg` that reads back as the same float, without a trailing ".0"."""
    text = repr(float(deg))
    return text[:-2] if text.endswith(".0") else text


def angled(deg: float, text: str | None = None) -> Instrument:
    """The angled fiber whose beam leaves `deg` degrees off the tip axis (0 < deg <= 90);
    `text` is what the user wrote, for the error message."""
    if not (math.isfinite(deg) and 0.0 < deg <= MAX_ANGLE_DEG):
        raise ParameterError(f"--fiber {text or f'angled:{deg}'!r}: the angle must be a number of degrees "
                             "in (0, 90] (0 is the traditional fiber)")
    return Instrument(ANGLED_PREFIX + _angle_text(deg), "traditional", math.radians(deg))


def parse_instrument(text: str | Instrument) -> Instrument:
    """The instrument named by `text` ("steerable", "traditional", "angled:30"); an
    Instrument is returned as is. ParameterError naming the value on anything else."""
    if isinstance(text, Instrument):
        return text
    word = str(text).strip().lower()
    if word == STEERABLE.name:
        return STEERABLE
    if word == TRADITIONAL.name:
        return TRADITIONAL
    if word.startswith(ANGLED_PREFIX):
        number = word[len(ANGLED_PREFIX):].strip().removesuffix("deg")
        try:
            deg = float(number)
        except ValueError:
            raise ParameterError(f"--fiber {text!r}: the angle {number!r} is not a number of degrees "
                                 "(allowed: angled:DEG with 0 < DEG <= 90)") from None
        return angled(deg, str(text))
    raise ParameterError(f"--fiber {text!r} is not allowed: must be {INSTRUMENT_HELP}")


def run_stem(anatomy: str, fiber: str | Instrument, seed: int | None, several_seeds: bool) -> str:
    """File stem of a coverage run's .ply and .png (sim.coverage.outputs):
    anatomy_<fiber slug> ("phantom-1_angled30" for angled:30), with _seed<N> where the
    batch has several seeds."""
    return f"{anatomy}_{parse_instrument(fiber).slug}" + (f"_seed{seed}" if several_seeds else "")


def instrument_body(instrument: str | Instrument) -> str:
    """The MuJoCo body ("steerable" or "traditional") that `instrument` is built from."""
    return parse_instrument(instrument).body


def instrument_order(instrument: str | Instrument) -> tuple[int, float]:
    """Sort key for tables: traditional, angled by angle, steerable."""
    inst = parse_instrument(instrument)
    rank = 2 if inst.body == "steerable" else (1 if inst.is_angled else 0)
    return rank, inst.beam_offset
