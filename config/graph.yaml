# The node graph, described once: the launcher (launch_graph) and, on a stock ROS
# install, launch/graph.launch.py both read this file.
#   bridge: sim | can   -- which robot interface; entries with a `bridge:` key start
#                          only for that choice (`launch_graph --bridge can`).
bridge: sim
use_sim_time: true
namespace: ""
nodes:
  - name: sim_bridge
    package: mujoco_sim_bridge
    executable: sim_bridge
    params: [mujoco_sim_bridge.yaml]
    bridge: sim
  - name: motor_emulator
    package: motor_bridge
    executable: motor_emulator
    params: [motor_bridge.yaml]
    bridge: can
  - name: motor_bridge
    package: motor_bridge
    executable: motor_bridge
    params: [motor_bridge.yaml]
    bridge: can
  - name: state_estimator
    package: state_estimator
    executable: state_estimator
    params: [state_estimator.yaml]
  - name: footstep_planner
    package: lip_footstep_planner
    executable: footstep_planner
    params: [lip_footstep_planner.yaml]
  - name: policy
    package: rl_locomotion_policy
    executable: policy
    params: [rl_locomotion_policy.yaml]
