"""Fixtures of the motor_bridge tests."""

from __future__ import annotations

import itertools
from collections.abc import Callable

import pytest

from motor_bridge.motor_map import BusSpec, MotorMap

_CHANNELS = itertools.count()


def _virtual_map(mmap: MotorMap) -> MotorMap:
    """The same motors with every bus on a fresh in-process python-can virtual channel."""
    tag = next(_CHANNELS)
    buses = {n: BusSpec(n, "virtual", f"motor-bridge-test-{tag}-{n}") for n in mmap.buses}
    return MotorMap(mmap.motors, buses, mmap.transmission, mmap.robot)


@pytest.fixture
def virtual_map() -> Callable[[MotorMap], MotorMap]:
    return _virtual_map
