# Parameters of the mujoco_sim_bridge node (sim_bridge). Loaded with --params-file by the
# launcher; the training environment reads the terrain and IMU entries with
# mujoco_sim_bridge.config.load_sim_config. Defaults live in mujoco_sim_bridge/config.py
# (PARAMETER_DEFAULTS); a test checks this file repeats them. Write floats with a decimal
# point (ROS parameters are typed).
/**:
  ros__parameters:
    timing_mode: realtime      # realtime | fast | lockstep
    sensor_rate: 500.0         # Hz: joint_states, imu/data, clock (realtime and fast modes)
    ground_truth_rate: 100.0   # Hz: ground_truth/odom, ground_truth/feet, ground_truth/contacts
    target_timeout: 0.1        # s of sim time without joint_targets before joint damping
    lockstep_timeout: 0.5      # s of wall time lockstep waits for joint_targets before carrying on
    model_path: ""             # MJCF override; empty: the model named in robot.yaml
    viewer: false              # mujoco.viewer window (only when a DISPLAY exists)
    record_path: ""            # .npz of qpos at 30 Hz written at shutdown, for `render --qpos`
    # Hardware in the loop (src/motor_bridge/README.md): can_emulator hosts emulated motor
    # controllers on the motor map's buses (emulator side); motor_bridge then owns
    # joint_targets, joint_states and bridge/*. Needs timing_mode realtime.
    actuation: internal_pd     # internal_pd | can_emulator
    motor_config_file: ""      # can_emulator: motor map; empty: config/motor_bridge.yaml
    imu:
      seed: 0
      gyro_noise_std: 0.0      # rad/s, white noise per axis
      gyro_bias: [0.0, 0.0, 0.0]   # rad/s
      accel_noise_std: 0.0     # m/s^2
      accel_bias: [0.0, 0.0, 0.0]  # m/s^2
    terrain:
      kind: flat               # flat | rough | gaps
      origin_x: -2.0           # m, centre of the first grid column
      origin_y: -2.0           # m, centre of the first grid row
      length: 8.0              # m along x
      width: 4.0               # m along y
      resolution: 0.05         # m per cell
      seed: 0                  # rough: random generator seed
      rough_height: 0.03       # m, rough: heights uniform in [0, rough_height]
      flat_radius: 0.5         # m, level disc around the start
      gap_start: 0.6           # m, x of the first gap's near edge
      gap_width: 0.1           # m
      gap_spacing: 0.5         # m, gap start to next gap start
      gap_depth: 0.5           # m
