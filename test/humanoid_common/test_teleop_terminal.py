"""The keyboard teleop in a real terminal (tmux): keys in, cmd_vel out, terminal restored."""

from __future__ import annotations

import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

from humanoid_common.graph import find_executable
from humanoid_common.teleop_keyboard import NOT_A_TTY_MESSAGE
from humanoid_common.testing import RosProbe, ros_env


def test_without_a_terminal_it_says_so_and_exits(tmp_path: Path) -> None:
    exe = find_executable("humanoid_common", "teleop_keyboard")
    result = subprocess.run(
        [str(exe)], stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=30, env=ros_env(1)
    )
    assert result.returncode == 1
    assert NOT_A_TTY_MESSAGE in result.stderr
    assert "Traceback" not in result.stderr


class Tmux:
    """A private tmux server (own socket) running one command in a detached session."""

    def __init__(self, socket: str, command: str, env: dict[str, str]) -> None:
        self.base = ["tmux", "-L", socket]
        self.env = env
        subprocess.run([*self.base, "-f", "/dev/null", "new-session", "-d", "-x", "120", "-y", "60", command],
                       check=True, env=env, timeout=10)

    def send(self, *keys: str) -> None:
        subprocess.run([*self.base, "send-keys", *keys], check=True, env=self.env, timeout=10)

    def screen(self) -> str:
        result = subprocess.run([*self.base, "capture-pane", "-p", "-S", "-200"], capture_output=True,
                                text=True, env=self.env, timeout=10)
        return result.stdout

    def kill(self) -> None:
        subprocess.run([*self.base, "kill-server"], capture_output=True, env=self.env, timeout=10)


@pytest.mark.skipif(shutil.which("tmux") is None, reason="tmux is not installed (apt-get install -y tmux)")
def test_keys_in_a_real_terminal_drive_cmd_vel(domain_id: int, tmp_path: Path) -> None:
    from geometry_msgs.msg import Twist

    from humanoid_common import ros_io

    exe = find_executable("humanoid_common", "teleop_keyboard")
    stty_file = tmp_path / "stty_after.txt"
    # After the teleop exits, record the terminal settings: raw mode must be undone.
    command = (f"{shlex.quote(str(exe))} --ros-args -p repeat_rate:=20.0; "
               f"stty -a > {shlex.quote(str(stty_file))}")
    probe = RosProbe(domain_id)
    received: list[Twist] = []
    probe.node.create_subscription(Twist, "cmd_vel", received.append, ros_io.topic_qos("cmd_vel"))
    tmux = Tmux(f"teleop-test-{domain_id}-{time.monotonic_ns()}", command, ros_env(domain_id))
    try:
        probe.wait_for_publishers("cmd_vel", timeout=20.0)
        probe.spin_until(lambda: len(received) > 0, 10.0, "the first repeated cmd_vel")

        def latest_becomes(vx: float, vy: float, wz: float, what: str) -> None:
            probe.spin_until(
                lambda: bool(received) and (received[-1].linear.x, received[-1].linear.y, received[-1].angular.z)
                == pytest.approx((vx, vy, wz)), 10.0, f"cmd_vel {what}",
            )

        latest_becomes(0.0, 0.0, 0.0, "zero before any key")
        tmux.send("i")
        latest_becomes(0.5, 0.0, 0.0, "forward after 'i'")
        tmux.send("J")
        latest_becomes(0.0, 0.5, 0.0, "left strafe after 'J'")
        tmux.send("q")
        latest_becomes(0.0, 0.55, 0.0, "faster after 'q'")

        tmux.send("Z")
        probe.spin_until(lambda: "unknown key Z" in tmux.screen(), 10.0, "the unknown key message on screen")
        count = len(received)
        probe.spin_until(lambda: len(received) >= count + 3, 5.0, "repeated cmd_vel after the unknown key")
        assert all((m.linear.x, m.linear.y) == pytest.approx((0.0, 0.55)) for m in received[count:])

        tmux.send("u")
        latest_becomes(0.55, 0.55, 1.1, "forward-left after 'u'")
        tmux.send("Space")
        latest_becomes(0.0, 0.0, 0.0, "stop after space")
        tmux.send("U")
        latest_becomes(0.55, 0.55, 0.0, "forward-left after 'U'")

        tmux.send("C-c")
        probe.spin_until(stty_file.exists, 10.0, "the teleop to exit on Ctrl-C")
        # Ctrl-C stops the robot on the way out.
        probe.spin_until(
            lambda: (received[-1].linear.x, received[-1].linear.y) == (0.0, 0.0), 5.0, "the zero command on exit"
        )
        probe.spin_until(lambda: stty_file.stat().st_size > 0, 5.0, "stty output")
        settings = stty_file.read_text().split()
        assert "icanon" in settings and "echo" in settings and "isig" in settings, settings
    except AssertionError:
        print(tmux.screen(), file=sys.stderr)
        raise
    finally:
        tmux.kill()
        probe.close()
