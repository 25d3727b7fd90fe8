"""Pure key -> velocity-command core of the keyboard teleop (no ROS, no terminal).

The key layout is teleop_twist_keyboard's, so anyone who has driven a ROS robot with it
can drive this one:

    u i o        U I O   (shift: holonomic, strafe)
    j k l        J K L
    m , .        M < >

    q/z  all speeds x1.1 / x0.9     w/x  linear only     e/c  angular only
    k or space: stop                t/b: linear.z up/down (ignored by this robot)

This robot's planner makes the heading follow atan2(vy, vx) and ignores angular.z, so
every movement key here carries its planar direction in linear.x / linear.y. The
unshifted keys additionally carry the stock angular.z (turn) value, so a differential-drive
consumer of the same topic still sees teleop_twist_keyboard's turning; on this robot it is
ignored. ``stock=True`` gives teleop_twist_keyboard's exact values instead (j/l only turn).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

# Direction of each movement key: (x, y, z, th) in units of speed (x, y, z) and turn (th).
# The stock (teleop_twist_keyboard) values; see PLANAR_OVERRIDES for this robot's mapping.
STOCK_MOVE_BINDINGS: dict[str, tuple[int, int, int, int]] = {
    "i": (1, 0, 0, 0), "o": (1, 0, 0, -1), "j": (0, 0, 0, 1), "l": (0, 0, 0, -1),
    "u": (1, 0, 0, 1), ",": (-1, 0, 0, 0), ".": (-1, 0, 0, 1), "m": (-1, 0, 0, -1),
    "O": (1, -1, 0, 0), "I": (1, 0, 0, 0), "J": (0, 1, 0, 0), "L": (0, -1, 0, 0),
    "U": (1, 1, 0, 0), "<": (-1, 0, 0, 0), ">": (-1, -1, 0, 0), "M": (-1, 1, 0, 0),
    "t": (0, 0, 1, 0), "b": (0, 0, -1, 0),
}

# The planar (x, y) direction each unshifted key means on the keyboard grid. The stock
# unshifted keys only turn sideways (j, l) or curve (u, o, m, .); with heading following
# the velocity direction, the same intent is a sideways (y) component.
PLANAR_OVERRIDES: dict[str, tuple[int, int]] = {
    "u": (1, 1), "o": (1, -1), "j": (0, 1), "l": (0, -1), "m": (-1, 1), ".": (-1, -1),
}

# Speed keys: (linear factor, angular factor), teleop_twist_keyboard's.
SPEED_BINDINGS: dict[str, tuple[float, float]] = {
    "q": (1.1, 1.1), "z": (0.9, 0.9),
    "w": (1.1, 1.0), "x": (0.9, 1.0),
    "e": (1.0, 1.1), "c": (1.0, 0.9),
}

STOP_KEYS = frozenset({"k", " "})
QUIT_KEYS = frozenset({"\x03", "\x04"})  # Ctrl-C, Ctrl-D (the tty is raw: no SIGINT)

HELP = """\
Keyboard teleop for the MIT Humanoid: publishes cmd_vel (geometry_msgs/Twist)
---------------------------
Moving around:              Holonomic (shift):
   u    i    o                 U    I    O
   j    k    l                 J    K    L
   m    ,    .                 M    <    >

i/, forward/back, j/l (J/L) left/right, u o m . (U O M >) diagonals.
The robot walks along linear.x/linear.y; its heading follows the velocity
direction and angular.z is ignored (published only for compatibility).

q/z : increase/decrease max speeds by 10%
w/x : increase/decrease only linear speed by 10%
e/c : increase/decrease only angular speed by 10%
k or space : stop        t/b : linear.z up/down (ignored by this robot)

Ctrl-C or Ctrl-D to quit
"""


@dataclass(frozen=True)
class Limits:
    """Upper bounds of the speed settings (m/s, rad/s); the speed keys never exceed them."""

    speed: float = 1.5
    turn: float = 2.0


@dataclass(frozen=True)
class TeleopState:
    """Direction of the last movement key and the current speed settings."""

    x: int = 0
    y: int = 0
    z: int = 0
    th: int = 0
    speed: float = 0.5  # m/s per unit of direction
    turn: float = 1.0  # rad/s per unit of th


@dataclass(frozen=True)
class Command:
    """The velocity command a state means (geometry_msgs/Twist fields that are used)."""

    linear_x: float
    linear_y: float
    linear_z: float
    angular_z: float


@dataclass(frozen=True)
class KeyResult:
    """Outcome of one key: the new state, what kind of key it was, a line for the user."""

    state: TeleopState
    kind: str  # "move", "speed", "stop", "quit" or "unknown"
    message: str


def move_binding(key: str, stock: bool = False) -> tuple[int, int, int, int] | None:
    """(x, y, z, th) direction of a movement key, None if the key is not one."""
    binding = STOCK_MOVE_BINDINGS.get(key)
    if binding is None or stock or key not in PLANAR_OVERRIDES:
        return binding
    x, y = PLANAR_OVERRIDES[key]
    return (x, y, binding[2], binding[3])


def describe(key: str) -> str:
    """A printable name for a key (control characters shown as ^X, space as 'space')."""
    if key == " ":
        return "space"
    # Control characters in caret notation (Ctrl-A is ^A, Escape is ^[), as terminals show them.
    return "".join("^" + chr(ord(c) + 64) if ord(c) < 32 else c for c in key)


def speed_line(state: TeleopState) -> str:
    return f"currently:\tspeed {state.speed:.3f} m/s\tturn {state.turn:.3f} rad/s"


def _apply_speed(state: TeleopState, factors: tuple[float, float], limits: Limits) -> TeleopState:
    # Clamped to the limits so repeated 'q' cannot walk the robot past its safe speed.
    return replace(
        state,
        speed=min(limits.speed, state.speed * factors[0]),
        turn=min(limits.turn, state.turn * factors[1]),
    )


def apply_key(state: TeleopState, key: str, limits: Limits = Limits(), stock: bool = False) -> KeyResult:
    """The new state after one key press; an unknown key leaves the state unchanged."""
    if key in QUIT_KEYS:
        return KeyResult(state, "quit", "quit")
    if key in STOP_KEYS:
        return KeyResult(replace(state, x=0, y=0, z=0, th=0), "stop", "stop")
    binding = move_binding(key, stock)
    if binding is not None:
        x, y, z, th = binding
        return KeyResult(replace(state, x=x, y=y, z=z, th=th), "move", f"move {describe(key)}")
    factors = SPEED_BINDINGS.get(key)
    if factors is not None:
        new = _apply_speed(state, factors, limits)
        return KeyResult(new, "speed", speed_line(new))
    return KeyResult(state, "unknown", f"unknown key {describe(key)}: command unchanged (k or space stops)")


def command(state: TeleopState) -> Command:
    """The Twist values of a state: direction times the speed settings."""
    return Command(
        linear_x=state.x * state.speed,
        linear_y=state.y * state.speed,
        linear_z=state.z * state.speed,
        angular_z=state.th * state.turn,
    )


def heading(cmd: Command) -> float | None:
    """The heading the robot will turn to for a command (rad), None when standing still."""
    if cmd.linear_x == 0.0 and cmd.linear_y == 0.0:
        return None
    return math.atan2(cmd.linear_y, cmd.linear_x)
