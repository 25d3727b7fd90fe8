# Parameters of the policy node (rl_locomotion_policy/policy_node.py).
/**:
  ros__parameters:
    # empty: the committed policy (src/rl_locomotion_policy/policies/walk/policy.pt)
    policy_path: ""
    # none | stand | walk: the mode entered at start-up (services policy/stand, policy/walk otherwise)
    autostart: "walk"
    # timer: 100 Hz on the node clock; gait_phase: one step per planner gait_phase message
    # (the chain sim -> estimator -> planner -> policy -> sim, in real time and lockstep)
    trigger: "gait_phase"
    # inputs older than this trip the policy to damping once targets flow
    max_input_age: 0.05
    # an input stamped further ahead of the node clock is refused (the last valid one kept)
    max_stamp_lead: 0.02
    # ticks in a row with every input fresh before the first targets (which release the
    # harness): 0.5 s for the chain to settle after start-up. Lockstep needs 1 (graph_demo.yaml).
    confirm_ticks: 50
    # no cmd_vel for this long: command zero (step in place)
    cmd_timeout: 0.5
    max_speed: 2.0
