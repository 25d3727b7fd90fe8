# Parameters of the lip_footstep_planner node(s). Loaded with --params-file by the launcher.
# Units: m, s, m/s, rad. See docs/lip_footstep_planner.md.
/**:
  ros__parameters:
    # gait and step pattern (paper Table I)
    # T_s (step_duration), w_hat (step_width) and the CoM offset are the robot's: config/robot.yaml
    replan_mode: every_tick      # every_tick (Sec. V-A-4, V-B: rough terrain, hardware) | step_start (training)
    offset_timing: step_start    # b_x, b_y of eq. 9 at dT = T_s (step_start) or at the current dT (remaining)
    # CoM height z_0 for omega_0 = sqrt(g / z_0)
    measured_height: true        # z_0 = CoM height above the support foot; false: nominal_com_height
    nominal_com_height: 0.58     # m
    min_com_height: 0.3          # m, clamp of the measured z_0
    max_com_height: 1.0          # m
    # command
    min_speed: 0.2               # m/s: slower commands step in place
    max_speed: 2.0               # m/s: faster commands are clamped
    reject_speed: 10.0           # m/s: faster commands are absurd and rejected
    cmd_timeout: 0.5             # s without cmd_vel before the command decays to zero
    cmd_deceleration: 4.0        # m/s^2, decay rate after the timeout
    # step constraints (our addition)
    min_separation: 0.2          # m, horizontal, swing target vs stance foot
    max_step_length: 1.0         # m, horizontal, swing target vs stance foot
    # integral speed feedback (our addition, speed_feedback.py): eq. 5 plans with |v_hat| + c,
    # c_dot = gain * clip(|v_hat| - v_along, +/- speed_max_error), |c| <= speed_max_correction;
    # c restarts when the command moves speed_reset_change from the one it was built for and
    # integrates once that command has been held speed_settle_time.
    # 0 gain = the paper's planner. The evaluation reads these values (docs/evaluation.md).
    speed_integral_gain: 1.0     # 1/s
    speed_max_error: 0.5         # m/s
    speed_max_correction: 0.7    # m/s
    speed_reset_change: 0.1      # m/s
    speed_settle_time: 2.0       # s
    # terrain (height_map topic)
    use_height_map: true
    foot_radius: 0.08            # m, footprint disc checked for flatness
    max_height_map_cells: 1000000  # larger maps are refused with a logged reason (the simulator publishes 80 x 160)
    max_height_difference: 0.05  # m, max - min height over the footprint of a flat cell
    max_terrain_shift: 0.4       # m, farthest a target moves to the nearest flat cell
    # inputs and run mode
    odom_timeout: 0.2            # s: older odom or feet stops the desired steps
    max_stamp_lead: 0.02         # s: odom or feet stamped further ahead of the clock is refused
    trigger: odom                # odom (once per odom message: the chain, in real time and lockstep) | timer (rate Hz)
    rate: 100.0                  # Hz
    frame_id: odom               # frame of odom, feet and everything published
