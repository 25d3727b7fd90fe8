# The node graph, described once: the launcher (launch_graph) and, on a stock ROS
# install, launch/graph.launch.py both read this file.
#   bridge: sim | can                     which robot interface (`launch_graph --bridge can`)
#   state_source: estimator | ground_truth  base state from the Kalman filter or the simulator
# An entry with a `bridge:` or `state_source:` key starts only for that choice;
# `ground_truth_remaps` apply when the state source is ground_truth.
bridge: sim
state_source: estimator
# Real time runs on the wall clock, as the robot does: the real-time simulator stamps its
# sensors with the system clock and publishes no /clock (graph_demo.yaml, in lockstep, runs
# the nodes on the simulator's /clock).
use_sim_time: false
# Every thread of every node process under SCHED_FIFO at this priority (Linux; root,
# CAP_SYS_NICE or an rtprio limit, else nice -10 with a warning): ordinary processes and
# the graph's own threads no longer preempt a hop or a bus cycle mid-way. 0: no FIFO.
# Wall-clock graphs only (docs/real_time.md, "Scheduling").
realtime_priority: 40
# The DDS transport of every node process (a Fast DDS profile, beside this file): UDP on
# 127.0.0.1, no shared memory. Under SCHED_FIFO the shared-memory transport stalled the
# writers of several nodes at once for 200-350 ms (docs/real_time.md, "Transport").
dds_profile: fastdds_loopback.xml
namespace: ""
nodes:
  - name: sim_bridge
    package: mujoco_sim_bridge
    executable: sim_bridge
    params: [mujoco_sim_bridge.yaml]
    bridge: sim
    # the clock source runs on wall time: on its own /clock its timers (realtime stepping,
    # the lockstep watchdog) would wait for a clock that only they advance
    use_sim_time: false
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
    parameters: {actuation: can_emulator, timing_mode: realtime}
  - name: motor_bridge
    package: motor_bridge
    executable: motor_bridge
    params: [motor_bridge.yaml]
    bridge: can
  - name: state_estimator
    package: state_estimator
    executable: state_estimator
    params: [state_estimator.yaml]
    state_source: estimator
  - name: footstep_planner
    package: lip_footstep_planner
    executable: footstep_planner
    params: [lip_footstep_planner.yaml]
    # the policy node gates the command (zero unless walking)
    remaps: {cmd_vel: policy/cmd_vel}
    ground_truth_remaps: {odom: ground_truth/odom, feet: ground_truth/feet}
  - name: policy
    package: rl_locomotion_policy
    executable: policy
    params: [rl_locomotion_policy.yaml]
    # the estimator's joint sample of each odom (100 Hz) rather than every 500 Hz sample
    remaps: {joint_states: estimator/joint_states}
    ground_truth_remaps: {odom: ground_truth/odom, feet: ground_truth/feet, joint_states: joint_states}
