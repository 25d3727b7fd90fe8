# Parameters of the motor_bridge and motor_emulator nodes, and the motor map both load
# (motor_bridge.motor_map.load_motor_map reads the `buses` and `motors` trees below).
# Loaded with --params-file by the launcher; units: rad, rad/s, N m, s, Hz.
/**:
  ros__parameters:
    # --- node (motor_bridge) ---
    rate: 500.0                 # Hz, one command per motor per cycle (firmware watchdog: 25 ms)
    target_timeout: 0.1         # s without joint_targets (once they flowed) -> damping
    motor_timeout: 0.1          # s without a reply from a motor (not disabled) -> fault
    enable_ramp_time: 2.0       # s, enabling ramps from the measured pose to q_ref
    damping_kd: 1.0             # N m s / rad per motor in damping and fault (Kp = 0)
    shutdown_damping_time: 2.0  # s of damping sent on SIGINT/SIGTERM if the motors are in motor mode
    # motor health (8-byte replies carry byte 6 temperature, byte 7 error code; 6- and 7-byte ones neither)
    temperature_offset: 0.0     # deg C = byte 6 - temperature_offset (the scale is the vendor's: check yours)
    temperature_warn: 70.0      # deg C: a warning on diagnostics
    temperature_fault: 85.0     # deg C: fault (every motor damping) while in motor mode
    frozen_encoder_time: 0.2    # s of bit-identical position and velocity replies ...
    frozen_encoder_torque_share: 0.5  # ... at >= this share of the motor's torque_limit: fault (frozen encoder)
    # --- node (motor_emulator) ---
    emulator_rate: 1000.0       # Hz, rotor dynamics step when not coupled to a simulation

    # CAN buses. On the robot: interface socketcan, channel can0..can3. Here SocketCAN
    # does not exist, so the default is udp_loopback (motor_bridge.transport): channel
    # "LOCAL_PORT:REMOTE_PORT" on 127.0.0.1 only; the emulator uses the mirrored ports.
    # About 3 motors fit one 1 Mbit/s bus at 1 kHz, hence four buses for ten motors.
    # Ports 7300-7307: below DDS's (7400 + 250 x domain) and outside Linux's ephemeral range
    # (32768-60999), where any process's outgoing socket can hold a port (the
    # emulator once failed to bind 47107 while the other nodes started).
    buses:
      can0: {interface: udp_loopback, channel: "7300:7301"}
      can1: {interface: udp_loopback, channel: "7302:7303"}
      can2: {interface: udp_loopback, channel: "7304:7305"}
      can3: {interface: udp_loopback, channel: "7306:7307"}

    # Motor map, one entry per joint of config/robot.yaml (same names). Motor-side angle
    # m = J q (ankle motor = knee + ankle); the protocol position is
    # p = direction * gear_ratio * m + zero_offset (gear_ratio 1: the firmware reports
    # the output shaft). Ranges [lo, hi] are the firmware's for that motor type.
    # The PD gains and torque limits are robot.yaml's (kp, kd, effort column), not here.
    motors:
      right_hip_yaw:   {can_id: 1, bus: can0, direction: 1.0, zero_offset: 0.0, gear_ratio: 1.0,
                        p_range: [-12.5, 12.5], v_range: [-65.0, 65.0], kp_range: [0.0, 500.0], kd_range: [0.0, 5.0], t_range: [-36.0, 36.0]}
      right_hip_abad:  {can_id: 2, bus: can0, direction: 1.0, zero_offset: 0.0, gear_ratio: 1.0,
                        p_range: [-12.5, 12.5], v_range: [-65.0, 65.0], kp_range: [0.0, 500.0], kd_range: [0.0, 5.0], t_range: [-36.0, 36.0]}
      right_hip_pitch: {can_id: 3, bus: can0, direction: 1.0, zero_offset: 0.0, gear_ratio: 1.0,
                        p_range: [-12.5, 12.5], v_range: [-65.0, 65.0], kp_range: [0.0, 500.0], kd_range: [0.0, 5.0], t_range: [-72.0, 72.0]}
      right_knee:      {can_id: 1, bus: can1, direction: 1.0, zero_offset: 0.0, gear_ratio: 1.0,
                        p_range: [-12.5, 12.5], v_range: [-65.0, 65.0], kp_range: [0.0, 500.0], kd_range: [0.0, 5.0], t_range: [-144.0, 144.0]}
      right_ankle:     {can_id: 2, bus: can1, direction: 1.0, zero_offset: 0.0, gear_ratio: 1.0,
                        p_range: [-12.5, 12.5], v_range: [-65.0, 65.0], kp_range: [0.0, 500.0], kd_range: [0.0, 5.0], t_range: [-72.0, 72.0]}
      left_hip_yaw:    {can_id: 1, bus: can2, direction: -1.0, zero_offset: 0.0, gear_ratio: 1.0,
                        p_range: [-12.5, 12.5], v_range: [-65.0, 65.0], kp_range: [0.0, 500.0], kd_range: [0.0, 5.0], t_range: [-36.0, 36.0]}
      left_hip_abad:   {can_id: 2, bus: can2, direction: -1.0, zero_offset: 0.0, gear_ratio: 1.0,
                        p_range: [-12.5, 12.5], v_range: [-65.0, 65.0], kp_range: [0.0, 500.0], kd_range: [0.0, 5.0], t_range: [-36.0, 36.0]}
      left_hip_pitch:  {can_id: 3, bus: can2, direction: -1.0, zero_offset: 0.0, gear_ratio: 1.0,
                        p_range: [-12.5, 12.5], v_range: [-65.0, 65.0], kp_range: [0.0, 500.0], kd_range: [0.0, 5.0], t_range: [-72.0, 72.0]}
      left_knee:       {can_id: 1, bus: can3, direction: -1.0, zero_offset: 0.0, gear_ratio: 1.0,
                        p_range: [-12.5, 12.5], v_range: [-65.0, 65.0], kp_range: [0.0, 500.0], kd_range: [0.0, 5.0], t_range: [-144.0, 144.0]}
      left_ankle:      {can_id: 2, bus: can3, direction: -1.0, zero_offset: 0.0, gear_ratio: 1.0,
                        p_range: [-12.5, 12.5], v_range: [-65.0, 65.0], kp_range: [0.0, 500.0], kd_range: [0.0, 5.0], t_range: [-72.0, 72.0]}
