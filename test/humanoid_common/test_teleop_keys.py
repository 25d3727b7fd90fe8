"""The pure key -> command core of the keyboard teleop, tested alone (no ROS, no terminal)."""

from __future__ import annotations

import math

import pytest

from humanoid_common import teleop_keys as tk
from humanoid_common.teleop_keyboard import SettingsError, validate_settings

START = tk.TeleopState(speed=0.5, turn=1.0)


def press(keys: str, state: tk.TeleopState = START, stock: bool = False) -> tk.TeleopState:
    for key in keys:
        state = tk.apply_key(state, key, stock=stock).state
    return state


@pytest.mark.parametrize(
    ("key", "expected"),
    [
        # key: (linear.x, linear.y, angular.z) at speed 0.5, turn 1.0
        ("i", (0.5, 0.0, 0.0)), (",", (-0.5, 0.0, 0.0)),
        ("j", (0.0, 0.5, 1.0)), ("l", (0.0, -0.5, -1.0)),
        ("u", (0.5, 0.5, 1.0)), ("o", (0.5, -0.5, -1.0)),
        ("m", (-0.5, 0.5, -1.0)), (".", (-0.5, -0.5, 1.0)),
        ("I", (0.5, 0.0, 0.0)), ("<", (-0.5, 0.0, 0.0)),
        ("J", (0.0, 0.5, 0.0)), ("L", (0.0, -0.5, 0.0)),
        ("U", (0.5, 0.5, 0.0)), ("O", (0.5, -0.5, 0.0)),
        ("M", (-0.5, 0.5, 0.0)), (">", (-0.5, -0.5, 0.0)),
    ],
)
def test_movement_keys_carry_the_planar_direction(key: str, expected: tuple[float, float, float]) -> None:
    cmd = tk.command(press(key))
    assert (cmd.linear_x, cmd.linear_y, cmd.angular_z) == pytest.approx(expected)


def test_lower_and_shifted_keys_walk_the_same_way_on_this_robot() -> None:
    # The heading follows atan2(vy, vx): a key and its shifted twin must mean the same walk.
    for lower, upper in zip("uiojlm,.", "UIOJLM<>", strict=True):
        a, b = tk.command(press(lower)), tk.command(press(upper))
        assert (a.linear_x, a.linear_y) == (b.linear_x, b.linear_y), (lower, upper)


def test_heading_follows_the_velocity_direction() -> None:
    assert tk.heading(tk.command(press("i"))) == pytest.approx(0.0)
    assert tk.heading(tk.command(press("J"))) == pytest.approx(math.pi / 2)
    assert tk.heading(tk.command(press("U"))) == pytest.approx(math.pi / 4)
    assert tk.heading(tk.command(press("k"))) is None


def test_stock_bindings_are_teleop_twist_keyboards() -> None:
    cmd = tk.command(press("j", stock=True))
    assert (cmd.linear_x, cmd.linear_y, cmd.angular_z) == (0.0, 0.0, 1.0)
    cmd = tk.command(press("o", stock=True))
    assert (cmd.linear_x, cmd.linear_y, cmd.angular_z) == (0.5, 0.0, -1.0)


@pytest.mark.parametrize("key", ["k", " "])
def test_k_and_space_stop(key: str) -> None:
    result = tk.apply_key(press("U"), key)
    assert result.kind == "stop"
    assert tk.command(result.state) == tk.Command(0.0, 0.0, 0.0, 0.0)
    assert result.state.speed == 0.5  # stopping keeps the speed settings


@pytest.mark.parametrize(
    ("key", "speed", "turn"),
    [("q", 0.55, 1.1), ("z", 0.45, 0.9), ("w", 0.55, 1.0), ("x", 0.45, 1.0), ("e", 0.5, 1.1), ("c", 0.5, 0.9)],
)
def test_speed_keys_scale_and_keep_the_direction(key: str, speed: float, turn: float) -> None:
    result = tk.apply_key(press("i"), key)
    assert result.kind == "speed"
    assert (result.state.speed, result.state.turn) == pytest.approx((speed, turn))
    assert tk.command(result.state).linear_x == pytest.approx(speed)
    assert "speed" in result.message


def test_speed_keys_never_exceed_the_limits() -> None:
    state = press("q" * 100, tk.TeleopState(speed=0.5, turn=1.0))
    assert state.speed == pytest.approx(tk.Limits().speed)
    assert state.turn == pytest.approx(tk.Limits().turn)


@pytest.mark.parametrize("key", ["Z", "a", "1", "\x1b[A", "\t", "K"])
def test_unknown_key_is_reported_and_changes_nothing(key: str) -> None:
    before = press("U")
    result = tk.apply_key(before, key)
    assert result.kind == "unknown"
    assert result.state == before
    assert result.message.startswith("unknown key ")
    assert result.message.isprintable()


@pytest.mark.parametrize("key", ["\x03", "\x04"])
def test_ctrl_c_and_ctrl_d_quit(key: str) -> None:
    assert tk.apply_key(START, key).kind == "quit"


def test_describe_names_control_keys() -> None:
    assert tk.describe(" ") == "space"
    assert tk.describe("\x1b[A") == "^[[A"
    assert tk.describe("\t") == "^I"


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"speed": 0.0}, "speed"), ({"speed": 9.0}, "speed"), ({"turn": float("nan")}, "turn"),
        ({"repeat_rate": -1.0}, "repeat_rate"), ({"key_timeout": -0.5}, "key_timeout"),
        ({"limits": tk.Limits(speed=-1.0)}, "speed_limit"),
    ],
)
def test_bad_settings_name_the_parameter(kwargs: dict, name: str) -> None:
    args = {"speed": 0.5, "turn": 1.0, "limits": tk.Limits(), "repeat_rate": 10.0, "key_timeout": 0.0} | kwargs
    with pytest.raises(SettingsError, match=f"parameter {name}="):
        validate_settings(**args)
