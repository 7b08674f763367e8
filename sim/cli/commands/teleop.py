"""`larynx-sim teleop`: drive the scene from the keyboard in the MuJoCo viewer.

Like the bench-top control panel of the paper's phantom experiment (section V): one
pair of keys (+/-) per degree of freedom. A key press moves the target by one step; the
rate-limited controller (sim.physics.controller) takes the physics there. The keys avoid the
letters, digits and symbols that the MuJoCo viewer already uses for its own toggles.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
import math
import os
import sys
import threading
import time

import numpy as np

from larynx_sim.models.endoscope.configuration_space import Q
from larynx_sim.models.errors import LarynxSimError
from larynx_sim.sim.cli.options import (
    add_anatomy_options,
    add_calibration_option,
    add_design_option,
    add_fiber_option,
    format_configuration,
    scene_description,
)

# GLFW key codes (glfw3.h), as the viewer's key_callback receives them.
KEY_SPACE, KEY_INSERT, KEY_DELETE = 32, 260, 261
KEY_RIGHT, KEY_LEFT, KEY_DOWN, KEY_UP = 262, 263, 264, 265
KEY_PAGE_UP, KEY_PAGE_DOWN, KEY_HOME, KEY_END = 266, 267, 268, 269
KEY_F8, KEY_F9 = 297, 298


@dataclass(frozen=True)
class KeyBinding:
    """One key: its GLFW code and label, the component of q it moves, the signed step
    per press [SI], and how the step is shown."""

    code: int
    label: str
    index: int
    step: float
    shown: str


KEY_MAP = (
    KeyBinding(KEY_UP, "Up", Q.TENDON, 0.1e-3, "tendon +0.1 mm (bend)"),
    KeyBinding(KEY_DOWN, "Down", Q.TENDON, -0.1e-3, "tendon -0.1 mm (straighten)"),
    KeyBinding(KEY_PAGE_UP, "Page Up", Q.FIBER_ADVANCE, 0.5e-3, "fiber advance +0.5 mm"),
    KeyBinding(KEY_PAGE_DOWN, "Page Down", Q.FIBER_ADVANCE, -0.5e-3, "fiber advance -0.5 mm"),
    KeyBinding(KEY_RIGHT, "Right", Q.FIBER_ROLL, math.radians(10.0), "fiber roll +10 deg"),
    KeyBinding(KEY_LEFT, "Left", Q.FIBER_ROLL, -math.radians(10.0), "fiber roll -10 deg"),
    KeyBinding(KEY_HOME, "Home", Q.ENDOSCOPE_ADVANCE, 1e-3, "endoscope advance +1 mm"),
    KeyBinding(KEY_END, "End", Q.ENDOSCOPE_ADVANCE, -1e-3, "endoscope advance -1 mm"),
    KeyBinding(KEY_INSERT, "Insert", Q.ENDOSCOPE_ROLL, math.radians(5.0), "endoscope roll +5 deg"),
    KeyBinding(KEY_DELETE, "Delete", Q.ENDOSCOPE_ROLL, -math.radians(5.0), "endoscope roll -5 deg"),
    KeyBinding(KEY_F9, "F9", Q.ENDOSCOPE_CURVATURE, 4.0, "endoscope curvature +4 1/m"),
    KeyBinding(KEY_F8, "F8", Q.ENDOSCOPE_CURVATURE, -4.0, "endoscope curvature -4 1/m"),
)
HOME_KEY = (KEY_SPACE, "Space", "all targets back to the start configuration")
_BY_CODE = {binding.code: binding for binding in KEY_MAP}


def apply_key(code: int, target: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              start: np.ndarray) -> np.ndarray | None:
    """The target after pressing key `code`, clipped to [lower, upper] (SI); None for a
    key that is not in the map."""
    if code == HOME_KEY[0]:
        return np.array(start, dtype=float)
    binding = _BY_CODE.get(code)
    if binding is None:
        return None
    new = np.array(target, dtype=float)
    new[binding.index] = min(max(new[binding.index] + binding.step, lower[binding.index]), upper[binding.index])
    return new


def format_key_map() -> str:
    """The key map as printed on start, one line per key."""
    lines = ["keys (in the viewer window):"]
    lines += [f"  {b.label:10s} {b.shown}" for b in KEY_MAP]
    lines.append(f"  {HOME_KEY[1]:10s} {HOME_KEY[2]}")
    return "\n".join(lines)


def register(subparsers) -> None:
    """Add the `teleop` subcommand."""
    p = subparsers.add_parser(
        "teleop", help="drive the endoscope and fiber from the keyboard in the MuJoCo viewer",
        description="Opens the MuJoCo viewer on the larynx scene with the physics running; keys move "
                    "each degree of freedom like the paper's bench-top control panel, under the rate "
                    "limits of the actuation unit. Needs a display; --print-keys works without one.")
    add_anatomy_options(p)
    add_fiber_option(p)
    add_calibration_option(p)
    add_design_option(p)
    p.add_argument("--print-keys", action="store_true", help="print the key map and exit (no display needed)")
    p.set_defaults(handler=cmd_teleop)


def _check_display() -> None:
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise LarynxSimError("teleop needs a display and there is none (DISPLAY and WAYLAND_DISPLAY are "
                             "unset); --print-keys shows the key map without one")


def cmd_teleop(args: argparse.Namespace) -> int:
    print(format_key_map())
    if args.print_keys:
        return 0
    _check_display()
    from larynx_sim.models.sheath.calibration import load_calibration
    from larynx_sim.models.sheath.design_file import load_design
    from larynx_sim.sim.physics.controller import Controller, calibrated_description
    from larynx_sim.sim.scene.builder import build

    calibration = load_calibration(args.calibration) if args.calibration else None
    description = scene_description(args, args.anatomy or "phantom-1", args.fiber, load_design(args.design))
    built = build(calibrated_description(description, calibration))
    controller = Controller(built, calibration)
    try:
        import mujoco.viewer
    except (ImportError, RuntimeError, AttributeError) as exc:
        raise LarynxSimError(f"the MuJoCo viewer cannot start: {exc}") from None
    _run_viewer(mujoco, built, controller)
    return 0


def _run_viewer(mujoco, built, controller) -> None:
    """Real-time loop: physics under the controller, the viewer synced about 60 times a second."""
    data = built.new_data()
    lock = threading.Lock()

    def on_key(code: int) -> None:
        with lock:
            new = apply_key(code, controller.target, controller.box.lower, controller.box.upper, controller.start)
            if new is not None:
                controller.set_target(new)
                print("target: " + format_configuration(controller.target), flush=True)

    frame = 1.0 / 60.0
    # The controller's model: the one it steps (its instrument contact margin, sim.physics.controller).
    with mujoco.viewer.launch_passive(controller.model, data, key_callback=on_key) as viewer:
        wall_start, sim_start = time.perf_counter(), data.time
        while viewer.is_running():
            behind = (time.perf_counter() - wall_start) - (data.time - sim_start)
            if behind > 0.25:  # the CPU cannot keep up: run slower than real time, do not pile up
                wall_start += behind - 0.25
            steps = min(max(int(behind / controller.dt), 0), int(5 * frame / controller.dt))
            with lock, viewer.lock():
                controller.step(data, steps)
            viewer.sync()
            time.sleep(frame)
