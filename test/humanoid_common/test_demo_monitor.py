"""The demo's monitor keeps state changes as events and leaves the 1 Hz summaries out."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from humanoid_common.demo_monitor import DemoMonitor
from humanoid_common.testing import next_domain_id


def _status(name: str, hardware_id: str, message: str, **values: str) -> DiagnosticStatus:
    return DiagnosticStatus(name=name, hardware_id=hardware_id, message=message,
                            values=[KeyValue(key=k, value=v) for k, v in values.items()])


def test_periodic_summaries_are_not_events_and_a_state_change_is() -> None:
    mon = DemoMonitor(next_domain_id())
    try:
        mon.sim_time = 3.0
        mon._on_diag(DiagnosticArray(status=[
            _status("state_estimator: summary", "state_estimator", "running", state="running"),
            _status("policy: published", "policy", "published messages", **{"published/joint_targets": "120"}),
            _status("footstep_planner: published", "footstep_planner", "published messages"),
            _status("policy: runtime", "policy", "standing -> walking: requested", state="walking"),
        ]))
        assert mon.rec.events == [(3.0, "policy", "standing -> walking: requested")]
        assert mon.policy_state == "walking"
    finally:
        mon.close()
