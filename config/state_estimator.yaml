# Parameters of the state_estimator node (loaded with --params-file by the launcher).
# Units: s, m, m/s, rad. Every value has its reason; see state_estimator/kalman.py for the
# equations and shared/reference/motor_and_estimator_facts.md for the reference tuning.
/**:
  ros__parameters:
    # --- input handling and safety -----------------------------------------------------
    # No IMU sample for this long: stop publishing, diagnostics ERROR, re-initialise the
    # filter when samples return. 50 ms = 25 missed samples at 500 Hz.
    imu_timeout: 0.05
    # joint_states older than this (stamp behind the IMU sample's stamp) are not used; the
    # estimator does not publish rather than fuse kinematics of a stale pose. 50 ms as above.
    joint_timeout: 0.05
    # An IMU sample that arrives before the joint sample of its stamp waits this long (wall
    # clock: time in transit) for it, then takes the newest joint sample before it: pairing
    # by stamp, not by which topic the executor served first, keeps the leg kinematics of
    # the IMU's instant (not the previous sample's, 10 ms old at 100 Hz) and makes replays
    # reproduce the run.
    # A simulator publishes both together, a hardware bridge within a bus cycle (~1 ms).
    joint_wait: 0.005
    # odom and feet go out once per control period (the planner and the policy tick at
    # 100 Hz): filtering every 500 Hz sample but publishing each would wake both consumers
    # five times per tick for nothing. 0 publishes every IMU sample.
    publish_rate: 100.0
    # A gait_phase message older than this is ignored and both feet are trusted (the
    # documented standing fallback). The planner publishes at 100 Hz: 20 missed messages.
    gait_phase_timeout: 0.2
    # Between planner messages (10 ms) the phase is extrapolated at 1 / (2 T_s) per second,
    # for at most this long, so the 1 kHz trust ramp is smooth rather than stepped at 100 Hz.
    gait_phase_max_extrapolation: 0.05
    # A sample stamped more than this behind the node's clock is stale and rejected. 0.5 s
    # tolerates scheduling hiccups on a loaded 2-core machine; 0 disables the check
    # (e.g. replaying a bag without use_sim_time).
    max_stamp_age: 0.5
    # Samples stamped more than this ahead of the node clock are refused as "future" (a wrong
    # clock or a forged stamp; accepted, it would make the true samples after it look out of
    # order). On one machine a sample is never ahead; in lockstep /clock may lag the sensors
    # by a period (graph_demo.yaml raises it). 0: no sample may be ahead.
    max_stamp_lead: 0.02
    # A sample that moved farther from the last good one than these rates allow (plus 0.05 rad)
    # is one outlier: refused and counted; one that agrees with the refused sample before it
    # is taken as a real jump. rad/s: the base's rotation, any joint (robot.yaml's fastest
    # joint limit is 48 rad/s).
    max_orientation_rate: 30.0
    max_joint_rate: 75.0
    # Minimum period of the throttled warning for rejected input (s).
    warn_period: 1.0
    # Covariances for odom when the IMU message carries none (covariance[0] = -1 or 0):
    # about (0.01 rad)^2 orientation and (0.01 rad/s)^2 rate, a typical MEMS IMU's figures.
    orientation_variance: 1.0e-4
    angular_velocity_variance: 1.0e-4

    # --- contact -----------------------------------------------------------------------
    # Trust ramp width as a fraction of the stance (Cheetah-Software: 0.2 at touchdown and
    # at lift-off).
    trust_window: 0.2
    # Kinematic contact check: a foot more than this above the lower foot (leg kinematics
    # only) is not trusted even if the schedule says stance. 0.05 m is below the swing
    # apex (about 0.06-0.1 m) and above stance-foot differences on flat ground (< 1 cm).
    # Set <= 0 on stairs or rough terrain.
    contact_height_threshold: 0.05
    # Point of a stance foot assumed still: "rolling" = toe/heel blend weighted to the lower
    # one (the line foot rocks about its toe or heel: in MuJoCo physics, held and swayed,
    # this cut the vertical velocity error from 0.020 to 0.003 m/s RMSE and the height
    # error from 1.1 cm to 3 mm); "sole" = the mid-foot sole site.
    contact_point: rolling
    # Width (m) of that blend: w_toe = 1 / (1 + exp((z_toe - z_heel) / width)). 3 mm: of
    # 1, 3, 6, 12 mm it gave the lowest vertical and lateral errors in that check.
    contact_blend_width: 0.003
    # Terrain height under a stance foot (flat ground at the odom origin's height).
    ground_height: 0.0

    # --- Kalman filter noise (variances; Cheetah-Software / Mini Cheetah reference) -----
    kalman:
      # Q_p = dt / 20 * 0.02 per step: the p += dt v model is nearly exact; a small value
      # lets position follow the kinematics.
      process_position: 0.02
      # Q_v = dt * 9.8 / 20 * 0.02 per step: accelerometer noise and bias, scaled by g.
      process_velocity: 0.02
      # Q_foot = dt * 0.002 per step for a trusted foot (a planted foot barely moves);
      # times 1 + (1 - trust) * 100 in swing, so the foot state follows the kinematics.
      process_foot: 0.002
      # R of base-minus-foot from leg kinematics (m^2): encoder and link-length errors,
      # never inflated (kinematics hold in swing too).
      sensor_position: 0.001
      # R of base velocity from the stance foot ((m/s)^2): joint velocity noise and foot
      # roll-over; times 1 + (1 - trust) * 100 when the foot is not trusted.
      sensor_velocity: 0.1
      # R of the stance foot height (m^2): ground unevenness; inflated like velocity.
      sensor_height: 0.001
      # The sensor_* values above are the Mini Cheetah's at dt = 0.002 s (500 Hz). The
      # filter uses R = R_ref * reference_dt / dt, so at 1 kHz (dt = 0.001) R doubles and
      # the information per second is the same at either rate. Q scales with dt itself.
      reference_dt: 0.002
      # Noise multiplier of an untrusted foot: 1 + (1 - trust) * high_suspect.
      high_suspect: 100.0
      # Initial covariance. Position: the odom origin is defined at initialisation, and
      # the leg kinematics place base and feet to about 1 cm. Velocity: unknown when the
      # filter (re)starts, up to ~1 m/s walking. (Cheetah uses 100 I for everything; the
      # measurements converge either way within tens of milliseconds.)
      initial_position_variance: 1.0e-4
      initial_velocity_variance: 1.0
      # Eigenvalue floor when a covariance that lost positive definiteness is repaired.
      min_eigenvalue: 1.0e-12
