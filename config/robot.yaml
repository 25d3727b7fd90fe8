# MIT Humanoid (legs): the one robot configuration that simulation, training, the
# policy node, the estimator and the motor bridge all load (humanoid_common.robot).
# Source: shared/reference/mit_humanoid_facts.md. Units: rad, rad/s, N m.
model: mit_humanoid.xml

# Joint order everywhere (policy action, joint_states, motor map): right leg, then left.
joints:
  #  name               lower   upper  vel   effort  q_ref
  - [right_hip_yaw,     -1.0,   1.0,   48.0,  34.0,   0.0]
  - [right_hip_abad,    -1.2,   1.2,   48.0,  34.0,   0.1]
  - [right_hip_pitch,   -1.5,   1.5,   40.0,  72.0,  -0.667751]
  - [right_knee,         0.0,   2.2,   20.0, 144.0,   1.4087]
  - [right_ankle,       -0.8,   0.8,   24.0,  68.0,  -0.708876]
  - [left_hip_yaw,      -1.0,   1.0,   48.0,  34.0,   0.0]
  - [left_hip_abad,     -1.2,   1.2,   48.0,  34.0,   0.1]
  - [left_hip_pitch,    -1.5,   1.5,   40.0,  72.0,  -0.667751]
  - [left_knee,          0.0,   2.2,   20.0, 144.0,   1.4087]
  - [left_ankle,        -0.8,   0.8,   24.0,  68.0,  -0.708876]

# Joint PD (paper Sec. IV-B), applied per MOTOR: tau_m = Kp (m_des - m) - Kd m_dot.
kp: 30.0
kd: 1.0

# Knee-ankle transmission: motor = J q with J[ankle, knee] = 1 (ankle motor angle =
# knee + ankle). "motor_space_pd" = the PD above runs on motor angles (as the paper's
# code and the hardware do). Equivalent joint-space knee/ankle stiffness:
# J^T Kp J = [[60, 30], [30, 30]], damping [[2, 1], [1, 1]]. The MJCF repeats the gains,
# the torque limits and J (its fixed ankle tendons): building a model checks them.
transmission: motor_space_pd

# Rates (paper Fig. 3): policy and planner at 100 Hz, PD at 1 kHz.
policy_dt: 0.01
physics_dt: 0.001

# Gait and step planner (paper Table I).
step_duration: 0.35
step_width: 0.3
# Whole-body CoM minus the base origin at q_ref, base frame (m): the planner's CoM is the
# base origin plus this, rotated (geometry.rigid_offset_com); checked against the model
# wherever the model is built (within COM_OFFSET_TOLERANCE).
com_offset: [0.0136, 0.0016, -0.0303]
base_height: 0.62
