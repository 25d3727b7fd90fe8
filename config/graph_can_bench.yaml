# A sim-less CAN test bench: motor_bridge against the standalone firmware emulator
# (motor_emulator, its own rotor dynamics), every frame on 127.0.0.1 (udp_loopback).
# For the bridge's state machine and bus timing by hand:
#   launch_graph --graph config/graph_can_bench.yaml --bridge can
# then `ros2 service call /bridge/enable std_srvs/srv/Trigger` and publish joint_targets.
# The full graph's `--bridge can` runs the simulator with emulated motors instead
# (config/graph.yaml, src/motor_bridge/README.md "Hardware in the loop").
bridge: can
state_source: estimator
use_sim_time: false
# DDS transport: as config/graph.yaml (UDP on 127.0.0.1, no shared memory)
dds_profile: fastdds_loopback.xml
namespace: ""
nodes:
  - name: motor_emulator
    package: motor_bridge
    executable: motor_emulator
    params: [motor_bridge.yaml]
  - name: motor_bridge
    package: motor_bridge
    executable: motor_bridge
    params: [motor_bridge.yaml]
