"""Keyframe trajectories of the six degrees of freedom, and their playback with physics.

Files are TOML or CSV, in edge units with the unit in the name (times in s, lengths in
mm, angles in deg, curvature in 1/m):

    t_s, endoscope_curvature_per_m, endoscope_roll_deg, endoscope_advance_mm,
    tendon_mm, fiber_roll_deg, fiber_advance_mm

TOML: an optional `[trajectory]` table (`description`) and one `[[keyframe]]` table per
keyframe with `t_s` and any of the other keys. CSV: a header row with `t_s` and any of
the other columns, one keyframe per row; an empty cell leaves that value out; lines
starting with `#` are comments. The first keyframe is at t_s = 0, times increase
strictly. Each degree of freedom is piecewise linear through the keyframes that give
it; one left out of the first keyframe starts from its start value (the controller's
start configuration), one never given holds its start value, and every value holds
after its last keyframe. The tendon is the commanded displacement at the actuation
unit.

Playback: `play(built, trajectory, fps)` steps the physics (the model's timestep) with
a rate-limited `sim.physics.controller.Controller` and yields `(t, data)` at each frame time
t = k / fps [s], k = 0, 1, ... up to the last keyframe. `data` is the live
mujoco.MjData of the run, the same object every frame: read or render it before
asking for the next frame, and copy what you keep (`data.site_xpos[i].copy()`, or
`copy.copy(data)` for a full snapshot).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from functools import cached_property
from importlib import resources
import math
from pathlib import Path

import mujoco
import numpy as np

from larynx_sim.models.endoscope.configuration_space import Q_EDGE_UNITS, Q_KEYS, Q_SIZE, Q_TO_SI
from larynx_sim.models.errors import InputFileError, ParameterError, PhysicsError
from larynx_sim.models.files.csv_table import CsvTable, parse_csv_table
from larynx_sim.models.files.input_files import parse_toml, read_text
from larynx_sim.models.sheath.calibration import TendonCalibration
from larynx_sim.sim.physics.controller import Controller
from larynx_sim.sim.scene.builder import BuiltScene
from larynx_sim.sim.scene.configuration import ConfigurationBox

TIME_KEY = "t_s"
# Longest trajectory [s]: an hour of simulated motion is 3.6 million physics steps (about
# ten minutes of computing here) and, at 30 fps, 108,000 frames; longer is a typo.
MAX_DURATION_S = 3600.0
MAX_KEYFRAMES = 100_000
VALUE_KEYS = Q_KEYS  # file key of each component of q, in q's order (models.endoscope.configuration_space)
_SHIPPED = "trajectories"


class SimulationError(PhysicsError):
    """The physics diverged during playback."""


@dataclass(frozen=True)
class Trajectory:
    """Keyframes: `times` (K,) [s], strictly increasing from 0; `values` (K, 6) in SI,
    Q_NAMES order, NaN where a keyframe leaves a degree of freedom out."""

    times: np.ndarray
    values: np.ndarray
    name: str = "<trajectory>"
    description: str = ""
    rows: tuple[int, ...] = field(default=())  # file row of each keyframe, for messages

    def __post_init__(self) -> None:
        times, values = np.asarray(self.times, float), np.asarray(self.values, float)
        if times.ndim != 1 or len(times) == 0 or values.shape != (len(times), Q_SIZE):
            raise ParameterError(f"{self.name}: needs at least one keyframe with 6 values each, got times "
                                 f"{times.shape} and values {values.shape}")
        if len(times) > MAX_KEYFRAMES:
            raise ParameterError(f"{self.name}: {len(times)} keyframes are not allowed: at most {MAX_KEYFRAMES}")
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)
        if not self.rows:
            object.__setattr__(self, "rows", tuple(range(1, len(times) + 1)))
        for k, t in enumerate(times):
            if not math.isfinite(t):
                raise ParameterError(f"{self._where(k)}: {TIME_KEY} = {t!r} is not allowed: must be finite")
            if t > MAX_DURATION_S:
                raise ParameterError(f"{self._where(k)}: {TIME_KEY} = {t:g} is not allowed: a trajectory lasts at most "
                                     f"{MAX_DURATION_S:g} s")
            if k == 0 and t != 0.0:
                raise ParameterError(f"{self._where(k)}: {TIME_KEY} = {t:g} is not allowed: the first keyframe "
                                     "must be at 0")
            if k > 0 and not t > times[k - 1]:
                raise ParameterError(f"{self._where(k)}: {TIME_KEY} = {t:g} is not allowed: times must increase "
                                     f"(previous keyframe at {times[k - 1]:g} s)")
        bad = np.argwhere(np.isinf(values))
        if len(bad):
            k, i = bad[0]
            raise ParameterError(f"{self._where(k)}: {VALUE_KEYS[i]} = {float(values[k, i] / Q_TO_SI[i])!r} is not "
                                 "allowed: must be finite")

    def _where(self, k: int) -> str:
        return f"{self.name} keyframe {self.rows[k]}"

    @property
    def duration(self) -> float:
        """Time of the last keyframe [s]."""
        return float(self.times[-1])

    def check(self, box: ConfigurationBox) -> None:
        """ParameterError naming keyframe, key, value and allowed range for the first value
        outside `box` (commanded q, SI)."""
        v = self.values
        outside = ~np.isnan(v) & ((v < box.lower - 1e-12) | (v > box.upper + 1e-12))
        if outside.any():
            k, i = np.argwhere(outside)[0]  # row-major: the first keyframe, then its first key
            f = Q_TO_SI[i]
            raise ParameterError(
                f"{self._where(k)} (t_s = {self.times[k]:g}): {VALUE_KEYS[i]} = {v[k, i] / f:g} is not "
                f"allowed: must be in [{box.lower[i] / f:g}, {box.upper[i] / f:g}] {Q_EDGE_UNITS[i]}")

    def without(self, components: np.ndarray) -> Trajectory:
        """A copy with the components of q marked in `components` (6,) bool left out."""
        values = self.values.copy()
        values[:, np.asarray(components, dtype=bool)] = np.nan
        return replace(self, values=values)

    @cached_property
    def _knots(self) -> tuple[tuple[np.ndarray, np.ndarray] | None, ...]:
        """Per component of q: the (times, values) of the keyframes that give it, or None."""
        knots = []
        for i in range(Q_SIZE):
            given = ~np.isnan(self.values[:, i])
            knots.append((self.times[given], self.values[given, i]) if given.any() else None)
        return tuple(knots)

    def targets(self, t: float, start) -> np.ndarray:
        """Commanded q [SI] at time t [s]; `start` (6,) fills what the keyframes leave out."""
        q = np.array(start, dtype=float)
        for i, knots in enumerate(self._knots):
            if knots is None:
                continue
            times, values = knots
            if times[0] > 0.0:  # left out of the first keyframe: from the start value
                times, values = np.concatenate([[0.0], times]), np.concatenate([[q[i]], values])
            q[i] = np.interp(t, times, values)
        return q


def _number(name: str, where: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"{name} {where}: {key} = {value!r} is not allowed: must be a finite number")
    return float(value)


def _from_records(records: list[tuple[int, dict]], name: str, description: str = "") -> Trajectory:
    """Keyframes from (row number, {key: value in file units}) pairs."""
    allowed = (TIME_KEY, *VALUE_KEYS)
    if not records:
        raise InputFileError(f"{name}: no keyframes")
    times, values = [], []
    for row, record in records:
        where = f"keyframe {row}"
        unknown = sorted(set(record) - set(allowed))
        if unknown:
            raise ParameterError(f"{name} {where}: unknown key {unknown[0]!r}; allowed: {', '.join(allowed)}")
        if TIME_KEY not in record:
            raise ParameterError(f"{name} {where}: {TIME_KEY} is missing")
        times.append(_number(name, where, TIME_KEY, record[TIME_KEY]))
        values.append([_number(name, where, key, record[key]) * f if key in record else math.nan
                       for key, f in zip(VALUE_KEYS, Q_TO_SI)])
    return Trajectory(times=np.array(times), values=np.array(values), name=name, description=description,
                      rows=tuple(row for row, _ in records))


def trajectory_from_toml(text: str, source: str = "<string>") -> Trajectory:
    """Parse a TOML trajectory (see the module docstring)."""
    doc = parse_toml(text, source)
    unknown = sorted(set(doc) - {"trajectory", "keyframe"})
    if unknown:
        raise ParameterError(f"{source}: unknown table [{unknown[0]}]; allowed: [trajectory], [[keyframe]]")
    meta, frames = doc.get("trajectory", {}), doc.get("keyframe", [])
    if not isinstance(meta, dict) or set(meta) - {"description"}:
        raise ParameterError(f"{source}: [trajectory] may hold only `description`")
    if not isinstance(frames, list) or not all(isinstance(f, dict) for f in frames):
        raise ParameterError(f"{source}: keyframes must be [[keyframe]] tables")
    return _from_records(list(enumerate(frames, start=1)), source, str(meta.get("description", "")))


def _csv_records(table: CsvTable) -> list[tuple[int, dict]]:
    """(row number, {key: value in file units}) per data row; an empty cell leaves its key out."""
    records = []
    for row, cells in enumerate(table.rows, start=1):
        record = {}
        for key, cell in cells.items():
            if not cell:
                continue
            try:
                record[key] = float(cell)
            except ValueError:
                raise ParameterError(f"{table.source} keyframe {row}: {key} = {cell!r} is not allowed: "
                                     "must be a finite number") from None
        records.append((row, record))
    return records


def trajectory_from_csv(text: str, source: str = "<string>") -> Trajectory:
    """Parse a CSV trajectory (see the module docstring; cells via models.files.csv_table); rows are
    numbered as data rows."""
    table = parse_csv_table(text, source, (TIME_KEY,), VALUE_KEYS, what="trajectory", comments=True,
                            blank_optional=True)
    return _from_records(_csv_records(table), source)


def shipped_trajectories() -> tuple[str, ...]:
    """Names of the trajectories shipped with the package (sim/physics/trajectories/*.toml)."""
    folder = resources.files("larynx_sim.sim.physics") / _SHIPPED
    return tuple(sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml")))


def load_trajectory(name_or_path: str | Path) -> Trajectory:
    """A shipped trajectory by name (e.g. `phantom-scan`) or a .toml / .csv file."""
    text_name = str(name_or_path)
    if text_name in shipped_trajectories():
        text = (resources.files("larynx_sim.sim.physics") / _SHIPPED / f"{text_name}.toml").read_text(encoding="utf-8")
        return trajectory_from_toml(text, source=text_name)
    path = Path(name_or_path)
    if path.suffix.lower() not in (".toml", ".csv"):
        raise InputFileError(f"trajectory {text_name!r} is neither a shipped one "
                             f"({', '.join(shipped_trajectories())}) nor a .toml or .csv file")
    text = read_text(path, "trajectory file")
    parse = trajectory_from_csv if path.suffix.lower() == ".csv" else trajectory_from_toml
    return parse(text, source=text_name)


def frame_times(trajectory: Trajectory, fps: float) -> np.ndarray:
    """t = k / fps [s] for k = 0, 1, ... up to the trajectory's duration."""
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not (math.isfinite(fps) and fps > 0.0):
        raise ParameterError(f"fps = {fps!r} is not allowed: must be a finite number > 0")
    return np.arange(math.floor(trajectory.duration * fps + 1e-9) + 1) / fps


def play(built: BuiltScene, trajectory: Trajectory, fps: float, calibration: TendonCalibration | None = None,
         controller: Controller | None = None, data: mujoco.MjData | None = None
         ) -> Iterator[tuple[float, mujoco.MjData]]:
    """Play `trajectory` on `built` with physics; yield (t [s], live data) at each frame.

    controller: defaults to Controller(built, calibration) (then `calibration` must match
    how the scene was built, see sim.physics.controller.calibrated_description); a controller
    passed in brings its own calibration and `calibration` is not used. data: defaults
    to built.new_data() (the `start` keyframe). Missing degrees of freedom hold the
    controller's setpoint at the start. The first frame (t = 0) is the state before any
    step. A fixed degree of freedom (the traditional fiber's tendon) ignores its
    keyframes. Raises ParameterError before the first step when a keyframe is outside the
    controller's box, SimulationError when the physics diverges.
    """
    controller = controller or Controller(built, calibration)
    # A degree of freedom the instrument lacks (the traditional fiber's tendon) is ignored.
    trajectory = trajectory.without(controller.box.lower == controller.box.upper)
    trajectory.check(controller.box)
    times = frame_times(trajectory, fps)
    data = data if data is not None else built.new_data()
    dt = controller.dt
    start = controller.setpoint.copy()
    bad_before = int(data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number)
    steps = 0
    for t in times:
        while steps * dt < t - 0.5 * dt:
            steps += 1
            controller.set_target(trajectory.targets(steps * dt, start))
            controller.step(data)
        if data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number > bad_before or not np.all(np.isfinite(data.qpos)):
            raise SimulationError(f"{trajectory.name}: the simulation diverged before t = {t:.3f} s")
        yield float(t), data
