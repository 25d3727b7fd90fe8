"""The contract module: gait phase and height map encodings, and that every type exists."""

from __future__ import annotations

import math

import pytest

from humanoid_common import contract


def test_gait_phase_round_trip_keeps_field_order() -> None:
    values = {name: float(i) + 0.5 for i, name in enumerate(contract.GAIT_PHASE_FIELDS)}
    data = contract.encode_gait_phase(values)
    assert data[contract.GAIT_PHASE_FIELDS.index("phase")] == values["phase"]
    assert contract.decode_gait_phase(data) == values


def test_gait_phase_rejects_wrong_layout_and_missing_fields() -> None:
    with pytest.raises(KeyError, match="remaining_time"):
        contract.encode_gait_phase({f: 0.0 for f in contract.GAIT_PHASE_FIELDS if f != "remaining_time"})
    with pytest.raises(ValueError, match="expected"):
        contract.decode_gait_phase([0.0, 1.0])
    with pytest.raises(ValueError, match="layout"):
        contract.decode_gait_phase([0.0] * len(contract.GAIT_PHASE_FIELDS), label="phase,stamp")


def test_height_map_label_round_trip_and_malformed() -> None:
    label = contract.encode_height_map_label("x", -2.5, 0.05)
    axis, origin, res = contract.decode_height_map_label(label)
    assert (axis, origin, res) == ("x", -2.5, 0.05)
    with pytest.raises(ValueError, match="malformed"):
        contract.decode_height_map_label("x-2.5")


def test_every_contract_type_and_qos_resolves() -> None:
    from humanoid_common import ros_io

    for name, topic in contract.TOPICS.items():
        cls = ros_io.topic_type(name)
        assert cls.__name__ == topic.type.split("/")[-1]
        assert ros_io.topic_qos(name) is ros_io.QOS_PROFILES[topic.qos]
        assert not name.startswith("/"), "topic names are relative"
    assert math.isclose(1.0 / contract.POLICY_RATE, 0.01)


def test_a_base_twist_beyond_a_walking_or_falling_robot_is_refused_naming_it() -> None:
    contract.check_base_twist((3.0, 4.0, 0.0), (0.0, 0.0, 20.0))  # 5 m/s and 20 rad/s: the limits themselves
    with pytest.raises(ValueError, match=r"implausible base speed 5\.1 m/s"):
        contract.check_base_twist((3.0, 4.0, 1.0), (0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"implausible base angular rate 20\.1 rad/s"):
        contract.check_base_twist((0.0, 0.0, 0.0), (20.1, 0.0, 0.0))


def _joint_message(names: list[str], position: list[float]) -> object:
    from types import SimpleNamespace

    return SimpleNamespace(name=names, position=position)


def test_joint_vector_maps_by_name_in_or_out_of_order_and_names_what_is_wrong() -> None:
    import numpy as np

    index_of = {"a": 0, "b": 1, "c": 2}
    in_order = contract.joint_vector(_joint_message(["a", "b", "c"], [1.0, 2.0, 3.0]), "position", index_of, 3)
    shuffled = contract.joint_vector(_joint_message(["c", "a", "b"], [3.0, 1.0, 2.0]), "position", index_of, 3)
    assert in_order.tolist() == shuffled.tolist() == [1.0, 2.0, 3.0]
    source = np.array([1.0, 2.0, 3.0])
    out = contract.joint_vector(_joint_message(["a", "b", "c"], source), "position", index_of, 3)
    out[0] = 9.0
    assert source[0] == 1.0  # a copy, not a view of the message
    for names, values, said in [
        (["a", "b", "c"], [1.0, math.nan, 3.0], r"missing or NaN joint value\(s\) for \['b'\]"),
        (["a", "b", "c"], [1.0, math.inf, 3.0], "non-finite position value"),
        (["a", "b"], [1.0, 2.0], r"missing or NaN joint value\(s\) for \['c'\]"),
        (["a", "b", "x"], [1.0, 2.0, 3.0], r"unknown joint name\(s\) \['x'\]"),
        (["a", "b", "c"], [1.0, 2.0], "position has 2 values for 3 names"),
        (["a", "a", "c"], [1.0, 2.0, 3.0], "duplicate joint names"),
    ]:
        with pytest.raises(ValueError, match=said):
            contract.joint_vector(_joint_message(names, values), "position", index_of, 3)
