<!--
  MIT Humanoid, legs actuated, arms fixed. Built for this project from
  shared/reference/mit_humanoid_facts.md (masses, inertias, joint origins, axes,
  limits, rotor inertia). Units: m, kg, rad, N m.

  Actuation convention (the one simulation, training and the motor bridge share):
  PD runs in MOTOR space, one position actuator per motor, Kp = 30, Kd = 1.
  The knee-ankle transmission makes the ankle motor angle m_ankle = q_knee + q_ankle,
  so the ankle motor drives the fixed tendon "<side>_ankle_motor" (knee + ankle);
  MuJoCo applies its force through the tendon Jacobian, i.e. tau_joint = J^T tau_motor.
  ctrl is the motor-space position target m_des = J q_des. forcerange clips each
  motor's torque at its effort limit.
-->
<mujoco model="mit_humanoid">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>

  <default>
    <geom contype="2" conaffinity="1" condim="3" friction="1.0 0.005 0.0001" rgba="0.6 0.6 0.7 1"/>
    <joint limited="true"/>
    <position kp="30" kv="1" forcelimited="true"/>
    <default class="leg">
      <!-- bit 4 lets the legs touch each other (self-collision termination) -->
      <geom contype="6" conaffinity="5" type="capsule" size="0.035"/>
    </default>
    <default class="foot">
      <geom contype="2" conaffinity="1" type="capsule" size="0.01" rgba="0.2 0.2 0.2 1"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="2" density="0"/>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.3 0.4 0.5" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="2"/>

    <body name="base" pos="0 0 0.66">
      <freejoint name="root"/>
      <inertial pos="0.009896 0.004771 0.100522" mass="8.52"
                fullinertia="0.172699 0.105949 0.091906 0.001419 0.004023 -0.001672"/>
      <geom name="torso" type="box" pos="0.023 0 0.08" size="0.075 0.15 0.175"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <camera name="track" mode="trackcom" pos="0.0 -2.5 0.3" xyaxes="1 0 0 0 0.1 1"/>

      <!-- Arms: rigid (shoulder pitch 0.524, elbow -1.57), lumped per side into one body. -->
      <body name="right_arm" pos="0 -0.2 0.23">
        <inertial pos="-0.0306 0 -0.077" mass="2.853734" diaginertia="0.02 0.02 0.005"/>
        <geom name="right_arm" type="capsule" fromto="0 0 0 0.12 0 -0.2" size="0.035" contype="2" conaffinity="1"/>
      </body>
      <body name="left_arm" pos="0 0.2 0.23">
        <inertial pos="-0.0306 0 -0.077" mass="2.853734" diaginertia="0.02 0.02 0.005"/>
        <geom name="left_arm" type="capsule" fromto="0 0 0 0.12 0 -0.2" size="0.035" contype="2" conaffinity="1"/>
      </body>

      <!-- ===================== right leg ===================== -->
      <body name="right_hip_yaw_link" pos="-0.00565 -0.082 -0.05735" euler="0 -0.174533 0">
        <joint name="right_hip_yaw" axis="0 0 1" range="-1.0 1.0" armature="0.01188" actuatorfrcrange="-34 34"/>
        <inertial pos="-0.064842 -0.000036 -0.06309" mass="0.84563" diaginertia="0.0015373 0.0014252 0.0012028"/>
        <body name="right_hip_abad_link" pos="-0.06435 0 -0.07499" euler="0 0.436332 0">
          <joint name="right_hip_abad" axis="-1 0 0" range="-1.2 1.2" armature="0.01188"/>
          <inertial pos="0.067232 -0.013018 0.000183" mass="1.208683" diaginertia="0.0017535 0.003338 0.0019927"/>
          <body name="right_upper_leg" pos="0.071 -0.0018375 0" euler="0 -0.261799 0">
            <joint name="right_hip_pitch" axis="0 1 0" range="-1.5 1.5" armature="0.0198"/>
            <inertial pos="0.013205 0.026986 -0.096021" mass="2.64093" diaginertia="0.0243761 0.0259015 0.0038929"/>
            <geom name="right_thigh" class="leg" fromto="0 0 -0.06 0 0 -0.22"/>
            <body name="right_lower_leg" pos="0 0 -0.2666">
              <joint name="right_knee" axis="0 1 0" range="0.0 2.2" armature="0.0792"/>
              <inertial pos="0.00528 0.001476 -0.13201" mass="0.3543355" diaginertia="0.003051 0.003033 0.0002529"/>
              <geom name="right_shank" class="leg" fromto="0 0 -0.05 0 0 -0.23"/>
              <body name="right_foot" pos="0 0 -0.2785">
                <joint name="right_ankle" axis="0 1 0" range="-0.8 0.8" armature="0.04752"/>
                <inertial pos="0.022623 0 -0.012826" mass="0.280951" diaginertia="0.0000842 0.0007959 0.0007681"/>
                <!-- line contact: toe x=+0.105, heel x=-0.045, sole z=-0.04 (capsule ends = radius inside) -->
                <geom name="right_sole" class="foot" fromto="-0.035 0 -0.03 0.095 0 -0.03"/>
                <site name="right_sole" pos="0.03 0 -0.04" size="0.005"/>
                <site name="right_toe" pos="0.105 0 -0.04" size="0.005"/>
                <site name="right_heel" pos="-0.045 0 -0.04" size="0.005"/>
                <site name="right_touch" type="box" pos="0.03 0 -0.03" size="0.085 0.02 0.02" rgba="0 0 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- ===================== left leg (mirror of the right) ===================== -->
      <body name="left_hip_yaw_link" pos="-0.00565 0.082 -0.05735" euler="0 -0.174533 0">
        <joint name="left_hip_yaw" axis="0 0 -1" range="-1.0 1.0" armature="0.01188"/>
        <inertial pos="-0.064842 0.000036 -0.06309" mass="0.84563" diaginertia="0.0015373 0.0014252 0.0012028"/>
        <body name="left_hip_abad_link" pos="-0.06435 0 -0.07499" euler="0 0.436332 0">
          <joint name="left_hip_abad" axis="1 0 0" range="-1.2 1.2" armature="0.01188"/>
          <inertial pos="0.067232 0.013018 0.000183" mass="1.208683" diaginertia="0.0017535 0.003338 0.0019927"/>
          <body name="left_upper_leg" pos="0.071 0.0018375 0" euler="0 -0.261799 0">
            <joint name="left_hip_pitch" axis="0 1 0" range="-1.5 1.5" armature="0.0198"/>
            <inertial pos="0.013205 -0.026986 -0.096021" mass="2.64093" diaginertia="0.0243761 0.0259015 0.0038929"/>
            <geom name="left_thigh" class="leg" fromto="0 0 -0.06 0 0 -0.22"/>
            <body name="left_lower_leg" pos="0 0 -0.2666">
              <joint name="left_knee" axis="0 1 0" range="0.0 2.2" armature="0.0792"/>
              <inertial pos="0.00528 -0.001476 -0.13201" mass="0.3543355" diaginertia="0.003051 0.003033 0.0002529"/>
              <geom name="left_shank" class="leg" fromto="0 0 -0.05 0 0 -0.23"/>
              <body name="left_foot" pos="0 0 -0.2785">
                <joint name="left_ankle" axis="0 1 0" range="-0.8 0.8" armature="0.04752"/>
                <inertial pos="0.022623 0 -0.012826" mass="0.280951" diaginertia="0.0000842 0.0007959 0.0007681"/>
                <geom name="left_sole" class="foot" fromto="-0.035 0 -0.03 0.095 0 -0.03"/>
                <site name="left_sole" pos="0.03 0 -0.04" size="0.005"/>
                <site name="left_toe" pos="0.105 0 -0.04" size="0.005"/>
                <site name="left_heel" pos="-0.045 0 -0.04" size="0.005"/>
                <site name="left_touch" type="box" pos="0.03 0 -0.03" size="0.085 0.02 0.02" rgba="0 0 0 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- ankle motor angle = knee + ankle joint angle (knee-ankle transmission) -->
    <fixed name="right_ankle_motor">
      <joint joint="right_knee" coef="1"/>
      <joint joint="right_ankle" coef="1"/>
    </fixed>
    <fixed name="left_ankle_motor">
      <joint joint="left_knee" coef="1"/>
      <joint joint="left_ankle" coef="1"/>
    </fixed>
  </tendon>

  <!-- Motor order = joint order (right leg, then left leg). -->
  <actuator>
    <position name="right_hip_yaw_motor" joint="right_hip_yaw" forcerange="-34 34"/>
    <position name="right_hip_abad_motor" joint="right_hip_abad" forcerange="-34 34"/>
    <position name="right_hip_pitch_motor" joint="right_hip_pitch" forcerange="-72 72"/>
    <position name="right_knee_motor" joint="right_knee" forcerange="-144 144"/>
    <position name="right_ankle_motor" tendon="right_ankle_motor" forcerange="-68 68"/>
    <position name="left_hip_yaw_motor" joint="left_hip_yaw" forcerange="-34 34"/>
    <position name="left_hip_abad_motor" joint="left_hip_abad" forcerange="-34 34"/>
    <position name="left_hip_pitch_motor" joint="left_hip_pitch" forcerange="-72 72"/>
    <position name="left_knee_motor" joint="left_knee" forcerange="-144 144"/>
    <position name="left_ankle_motor" tendon="left_ankle_motor" forcerange="-68 68"/>
  </actuator>

  <sensor>
    <framequat name="imu_quat" objtype="site" objname="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_acc" site="imu"/>
    <velocimeter name="imu_vel" site="imu"/>
    <touch name="right_touch" site="right_touch"/>
    <touch name="left_touch" site="left_touch"/>
    <!-- for training and evaluation (whole-body CoM, soles, motor torques, self-collision) -->
    <subtreecom name="com_pos" body="base"/>
    <subtreelinvel name="com_vel" body="base"/>
    <framepos name="right_sole_pos" objtype="site" objname="right_sole"/>
    <framequat name="right_sole_quat" objtype="site" objname="right_sole"/>
    <framepos name="left_sole_pos" objtype="site" objname="left_sole"/>
    <framequat name="left_sole_quat" objtype="site" objname="left_sole"/>
    <actuatorfrc name="right_hip_yaw_tau" actuator="right_hip_yaw_motor"/>
    <actuatorfrc name="right_hip_abad_tau" actuator="right_hip_abad_motor"/>
    <actuatorfrc name="right_hip_pitch_tau" actuator="right_hip_pitch_motor"/>
    <actuatorfrc name="right_knee_tau" actuator="right_knee_motor"/>
    <actuatorfrc name="right_ankle_tau" actuator="right_ankle_motor"/>
    <actuatorfrc name="left_hip_yaw_tau" actuator="left_hip_yaw_motor"/>
    <actuatorfrc name="left_hip_abad_tau" actuator="left_hip_abad_motor"/>
    <actuatorfrc name="left_hip_pitch_tau" actuator="left_hip_pitch_motor"/>
    <actuatorfrc name="left_knee_tau" actuator="left_knee_motor"/>
    <actuatorfrc name="left_ankle_tau" actuator="left_ankle_motor"/>
    <contact name="legs_touch" subtree1="right_hip_yaw_link" subtree2="left_hip_yaw_link" num="1" data="found"/>
  </sensor>

  <keyframe>
    <!-- q_ref stance; base height set so the soles touch the floor -->
    <key name="q_ref" qpos="0 0 0.6175 1 0 0 0  0 0.1 -0.667751 1.4087 -0.708876  0 0.1 -0.667751 1.4087 -0.708876"/>
  </keyframe>
</mujoco>
