# The demo's graph (humanoid_common.walk_demo, scripts/demo.sh): the nodes of graph.yaml
# with the parameters of a deterministic, headless closed loop. A test checks the node
# list matches graph.yaml; only the `parameters:` below differ.
#   sim_bridge       timing_mode lockstep: one joint_targets message advances one policy
#                    period, so the loop runs as fast as the slowest node allows and never
#                    drops behind real time on a loaded machine. lockstep_timeout 2 s
#                    (default 0.5 s): a policy starved for half a second on 2 loaded cores
#                    is slow, not dead; a dead one is noticed 2 s of wall time later.
#   footstep_planner trigger odom: one plan per estimator odom (the lockstep chain
#                    sim -> estimator -> planner -> policy -> sim).
#   policy           autostart none: the driver requests policy/stand once every input is
#                    flowing, so the first target (which releases the harness) never
#                    answers inputs that were stamped before /clock arrived.
#   hil_sim, motor_bridge  (bridge can) timing_mode lockstep: hardware in the loop paced by the
#                    bus, one bridge period of physics per command cycle, held at the
#                    policy's last target plus one period; so the whole can graph runs on
#                    the simulator's /clock too (use_sim_time can: true, unlike graph.yaml's
#                    robot-like wall time). Sensors at 100 Hz: the odom-triggered planner
#                    and the gait_phase-triggered policy then tick once per policy period,
#                    as in the sim bridge's lockstep. Real time needs more than 2 cores here.
bridge: sim
state_source: estimator
use_sim_time: {sim: true, can: true}
# DDS transport: as config/graph.yaml (UDP on 127.0.0.1, no shared memory)
dds_profile: fastdds_loopback.xml
namespace: ""
nodes:
  - name: sim_bridge
    package: mujoco_sim_bridge
    executable: sim_bridge
    params: [mujoco_sim_bridge.yaml]
    bridge: sim
    use_sim_time: false  # the clock source runs on wall time (see graph.yaml)
    parameters: {timing_mode: lockstep, lockstep_timeout: 2.0}
  # bridge can: hardware in the loop in simulation. The simulator hosts emulated motor
  # controllers on the emulator side of motor_bridge.yaml's buses (udp_loopback only: it
  # refuses a real bus) and applies their torques; motor_bridge owns joint_targets,
  # joint_states and bridge/*. The harness lets go on sim/release. Its own node name:
  # it is not the robot interface (motor_bridge is). On the robot: a graph without this
  # entry, buses on socketcan.
  - name: hil_sim
    package: mujoco_sim_bridge
    executable: sim_bridge
    params: [mujoco_sim_bridge.yaml]
    bridge: can
    use_sim_time: false
    parameters: {actuation: can_emulator, timing_mode: lockstep, lockstep_timeout: 2.0, sensor_rate: 100.0}
  - name: motor_bridge
    package: motor_bridge
    executable: motor_bridge
    params: [motor_bridge.yaml]
    bridge: can
    # its timeouts are on the wall clock (a hardware driver), and lockstep runs at about a
    # fifth of real time here: 2 s without joint_targets means a dead policy (as the
    # simulator's lockstep_timeout), 0.5 s without a reply a dead emulator
    parameters: {target_timeout: 2.0, motor_timeout: 0.5}
  - name: state_estimator
    package: state_estimator
    executable: state_estimator
    params: [state_estimator.yaml]
    state_source: estimator
    # the sensors of a lockstep period come with its /clock, which may reach this node a
    # period or two after them
    parameters: {max_stamp_lead: 0.1}
  - name: footstep_planner
    package: lip_footstep_planner
    executable: footstep_planner
    params: [lip_footstep_planner.yaml]
    parameters: {trigger: odom, max_stamp_lead: 0.1}  # lockstep: odom may come before its /clock
    remaps: {cmd_vel: policy/cmd_vel}
    ground_truth_remaps: {odom: ground_truth/odom, feet: ground_truth/feet}
  - name: policy
    package: rl_locomotion_policy
    executable: policy
    params: [rl_locomotion_policy.yaml]
    parameters: {autostart: none, trigger: gait_phase, confirm_ticks: 1, max_stamp_lead: 0.1}  # lockstep: nothing to settle
    # the estimator's joint sample of each odom (100 Hz) rather than every 500 Hz sample
    remaps: {joint_states: estimator/joint_states}
    ground_truth_remaps: {odom: ground_truth/odom, feet: ground_truth/feet, joint_states: joint_states}
