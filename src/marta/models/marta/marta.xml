<!--
  Marta humanoid (robot only). 25 actuated DOF, 0.956 m, 8.0 kg.
  Authored from the thesis's facts (Table 5, section 6.1); every number is sourced in README.md
  beside this file. Frame: the robot faces +x, +y is its left, +z is up. Body origins sit on
  joint axes; masses are placed on geoms where the real parts are (servos, batteries, computer).
  Collision bits: floor contype 1; leg/feet geoms contype 2 (collide with each other and the
  floor); everything else collides with the floor only.
-->
<mujoco model="marta">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="marta">
      <joint limited="true" damping="0.894" armature="0.012" frictionloss="0.09"/>
      <geom contype="0" conaffinity="1" condim="3" friction="1.0 0.005 0.0001" rgba="0.85 0.85 0.88 1"/>
      <site group="4"/>
      <position kp="60" forcerange="-7.3 7.3" inheritrange="1"/>
      <default class="ax12">
        <joint damping="0.243" armature="0.003" frictionloss="0.02"/>
        <position kp="8" forcerange="-1.5 1.5" inheritrange="1"/>
      </default>
      <default class="leg">
        <geom contype="2" conaffinity="3" rgba="0.25 0.45 0.80 1"/>
      </default>
      <default class="pad">
        <geom type="sphere" size="0.006" contype="0" conaffinity="1" mass="0.002" rgba="0.9 0.2 0.2 1"/>
        <site type="sphere" size="0.012" group="4" rgba="1 0 0 0.3"/>
      </default>
      <default class="servo">
        <geom type="box" size="0.0205 0.0205 0.0305" mass="0.165" rgba="0.15 0.15 0.15 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="pelvis" pos="0 0 0.47" childclass="marta">
      <freejoint name="root"/>
      <site name="pelvis_imu" pos="0 0 0" size="0.01"/>
      <geom name="pelvis" type="box" size="0.05 0.09 0.025" mass="0.25"/>
      <geom name="waist_yaw_servo" class="servo" pos="0 0 0.03" euler="1.5708 0 0"/>
      <geom name="left_hip_yaw_servo" class="servo" pos="0 0.055 0.005" size="0.0205 0.0205 0.02"/>
      <geom name="right_hip_yaw_servo" class="servo" pos="0 -0.055 0.005" size="0.0205 0.0205 0.02"/>

      <!-- 3-DOF spherical waist: three hinges whose axes intersect at one point -->
      <body name="waist_yaw_link" pos="0 0 0.05">
        <joint name="waist_yaw" axis="0 0 1" range="-1.0 1.0"/>
        <geom name="waist_roll_servo" class="servo" pos="0 0 0.0" size="0.0205 0.0305 0.0205"/>
        <geom name="waist_yaw_bracket" type="box" size="0.03 0.03 0.004" pos="0 0 -0.024" mass="0.03"/>
        <body name="waist_roll_link" pos="0 0 0">
          <joint name="waist_roll" axis="1 0 0" range="-0.5 0.5"/>
          <geom name="waist_pitch_servo" class="servo" pos="0 0 0.0" size="0.0305 0.0205 0.0205"/>
          <geom name="waist_roll_bracket" type="box" size="0.004 0.03 0.03" pos="-0.034 0 0" mass="0.03"/>
          <body name="chest" pos="0 0 0">
            <joint name="waist_pitch" axis="0 1 0" range="-0.6 0.8"/>
            <site name="chest_imu" pos="0 0 0.16" size="0.01"/>
            <geom name="chest" type="box" size="0.06 0.10 0.125" pos="0 0 0.165" mass="0.8578"/>
            <geom name="battery_left" type="box" size="0.07 0.022 0.018" pos="0.02 0.05 0.07" mass="0.45" rgba="0.9 0.6 0.1 1"/>
            <geom name="battery_right" type="box" size="0.07 0.022 0.018" pos="0.02 -0.05 0.07" mass="0.45" rgba="0.9 0.6 0.1 1"/>
            <geom name="computer" type="box" size="0.015 0.057 0.055" pos="-0.045 0 0.17" mass="0.40" rgba="0.2 0.2 0.25 1"/>
            <geom name="left_shoulder_pitch_servo" class="servo" pos="0 0.095 0.24" euler="1.5708 0 0"/>
            <geom name="right_shoulder_pitch_servo" class="servo" pos="0 -0.095 0.24" euler="1.5708 0 0"/>
            <geom name="neck_yaw_servo" type="box" size="0.016 0.025 0.02" pos="0 0 0.28" mass="0.0546" rgba="0.15 0.15 0.15 1"/>

            <body name="neck" pos="0 0 0.30">
              <joint name="neck_yaw" class="ax12" axis="0 0 1" range="-1.5 1.5"/>
              <geom name="head_pitch_servo" type="box" size="0.016 0.025 0.02" pos="0 0 0.015" mass="0.0546" rgba="0.15 0.15 0.15 1"/>
              <geom name="neck_bracket" type="box" size="0.02 0.02 0.004" pos="0 0 -0.006" mass="0.02"/>
              <body name="head" pos="0 0 0.03">
                <joint name="head_pitch" class="ax12" axis="0 1 0" range="-0.6 0.6"/>
                <geom name="head" type="box" size="0.05 0.05 0.056" pos="0.01 0 0.053" mass="0.10"/>
                <geom name="camera" type="box" size="0.012 0.047 0.015" pos="0.06 0 0.06" mass="0.10" rgba="0.1 0.1 0.1 1"/>
              </body>
            </body>

            <body name="left_shoulder" pos="0 0.125 0.24">
              <joint name="left_shoulder_pitch" axis="0 -1 0" range="-3.0 3.0"/>
              <geom name="left_shoulder_roll_servo" class="servo" pos="0 0.02 0" size="0.0205 0.0205 0.0305"/>
              <geom name="left_shoulder_bracket" type="box" size="0.02 0.004 0.02" pos="0 -0.004 0" mass="0.02"/>
              <body name="left_upper_arm" pos="0 0.02 0">
                <joint name="left_shoulder_roll" axis="1 0 0" range="-0.3 2.5"/>
                <geom name="left_elbow_servo" class="servo" pos="0 0 -0.14"/>
                <geom name="left_upper_arm" type="capsule" fromto="0 0 -0.02 0 0 -0.11" size="0.018" mass="0.06"/>
                <body name="left_forearm" pos="0 0 -0.16">
                  <joint name="left_elbow_pitch" axis="0 -1 0" range="-0.1 2.3"/>
                  <geom name="left_forearm" type="capsule" fromto="0 0 -0.01 0 0 -0.15" size="0.018" mass="0.12"/>
                </body>
              </body>
            </body>
            <body name="right_shoulder" pos="0 -0.125 0.24">
              <joint name="right_shoulder_pitch" axis="0 -1 0" range="-3.0 3.0"/>
              <geom name="right_shoulder_roll_servo" class="servo" pos="0 -0.02 0" size="0.0205 0.0205 0.0305"/>
              <geom name="right_shoulder_bracket" type="box" size="0.02 0.004 0.02" pos="0 0.004 0" mass="0.02"/>
              <body name="right_upper_arm" pos="0 -0.02 0">
                <joint name="right_shoulder_roll" axis="1 0 0" range="-2.5 0.3"/>
                <geom name="right_elbow_servo" class="servo" pos="0 0 -0.14"/>
                <geom name="right_upper_arm" type="capsule" fromto="0 0 -0.02 0 0 -0.11" size="0.018" mass="0.06"/>
                <body name="right_forearm" pos="0 0 -0.16">
                  <joint name="right_elbow_pitch" axis="0 -1 0" range="-0.1 2.3"/>
                  <geom name="right_forearm" type="capsule" fromto="0 0 -0.01 0 0 -0.15" size="0.018" mass="0.12"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- Legs: yaw, then roll and pitch on intersecting axes at the hip, knee, ankle pitch
           and roll on intersecting axes, and a toe joint. -->
      <body name="left_hip_yaw_link" pos="0 0.055 -0.01">
        <joint name="left_hip_yaw" axis="0 0 1" range="-0.6 0.6"/>
        <geom name="left_hip_roll_servo" class="servo" pos="0 0 -0.02" size="0.0305 0.0205 0.0205"/>
        <geom name="left_hip_yaw_bracket" type="box" size="0.03 0.03 0.004" pos="0 0 0.004" mass="0.03"/>
        <body name="left_hip_roll_link" pos="0 0 -0.035">
          <joint name="left_hip_roll" axis="1 0 0" range="-0.7 0.7"/>
          <geom name="left_hip_pitch_servo" class="servo" pos="0 0 0" size="0.0205 0.0305 0.0205"/>
          <geom name="left_hip_roll_bracket" type="box" size="0.03 0.004 0.03" pos="0 0.034 0" mass="0.03"/>
          <body name="left_thigh" pos="0 0 0">
            <joint name="left_hip_pitch" axis="0 -1 0" range="-1.4 1.6"/>
            <geom name="left_thigh" class="leg" type="capsule" fromto="0 0 -0.03 0 0 -0.15" size="0.026" mass="0.15"/>
            <geom name="left_knee_servo" class="servo" pos="0 0 -0.165" size="0.0205 0.0305 0.0205"/>
            <body name="left_shank" pos="0 0 -0.19">
              <joint name="left_knee_pitch" axis="0 -1 0" range="-2.2 0.05"/>
              <geom name="left_shank" class="leg" type="capsule" fromto="0 0 -0.03 0 0 -0.13" size="0.025" mass="0.13"/>
              <geom name="left_ankle_pitch_servo" class="servo" pos="0 0 -0.155" size="0.0205 0.0305 0.0205"/>
              <body name="left_ankle_link" pos="0 0 -0.19">
                <joint name="left_ankle_pitch" axis="0 -1 0" range="-1.0 1.0"/>
                <geom name="left_ankle_roll_servo" class="servo" pos="0 0 0" size="0.0305 0.0205 0.0150"/>
                <geom name="left_ankle_bracket" type="box" size="0.03 0.03 0.003" pos="0 0 0.017" mass="0.02"/>
                <site name="left_ankle" pos="0 0 0" size="0.008"/>
                <body name="left_foot" pos="0 0 0">
                  <joint name="left_ankle_roll" axis="1 0 0" range="-0.6 0.6"/>
                  <site name="left_foot_imu" pos="0.01 0 -0.025" size="0.008"/>
                  <geom name="left_sole" class="leg" type="box" size="0.055 0.0425 0.01" pos="0.01 0 -0.031" mass="0.09"/>
                  <geom name="left_toe_servo" class="servo" pos="0.02 0 -0.012" size="0.0305 0.0205 0.0090"/>
                  <geom name="left_pad_heel_in" class="pad" pos="-0.035 -0.036 -0.039"/>
                  <geom name="left_pad_heel_out" class="pad" pos="-0.035 0.036 -0.039"/>
                  <geom name="left_pad_mid_in" class="pad" pos="0.01 -0.036 -0.039"/>
                  <geom name="left_pad_mid_out" class="pad" pos="0.01 0.036 -0.039"/>
                  <geom name="left_pad_ball_in" class="pad" pos="0.055 -0.036 -0.039"/>
                  <geom name="left_pad_ball_out" class="pad" pos="0.055 0.036 -0.039"/>
                  <site name="left_fsr_heel_in" class="pad" pos="-0.035 -0.036 -0.039"/>
                  <site name="left_fsr_heel_out" class="pad" pos="-0.035 0.036 -0.039"/>
                  <site name="left_fsr_mid_in" class="pad" pos="0.01 -0.036 -0.039"/>
                  <site name="left_fsr_mid_out" class="pad" pos="0.01 0.036 -0.039"/>
                  <site name="left_fsr_ball_in" class="pad" pos="0.055 -0.036 -0.039"/>
                  <site name="left_fsr_ball_out" class="pad" pos="0.055 0.036 -0.039"/>
                  <body name="left_toe" pos="0.065 0 -0.031">
                    <joint name="left_toe_pitch" axis="0 -1 0" range="-0.6 0.6"/>
                    <geom name="left_toe" class="leg" type="box" size="0.02 0.0425 0.01" pos="0.02 0 0" mass="0.04"/>
                    <geom name="left_pad_toe" class="pad" pos="0.025 0 -0.008"/>
                    <site name="left_fsr_toe" class="pad" pos="0.025 0 -0.008"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <body name="right_hip_yaw_link" pos="0 -0.055 -0.01">
        <joint name="right_hip_yaw" axis="0 0 1" range="-0.6 0.6"/>
        <geom name="right_hip_roll_servo" class="servo" pos="0 0 -0.02" size="0.0305 0.0205 0.0205"/>
        <geom name="right_hip_yaw_bracket" type="box" size="0.03 0.03 0.004" pos="0 0 0.004" mass="0.03"/>
        <body name="right_hip_roll_link" pos="0 0 -0.035">
          <joint name="right_hip_roll" axis="1 0 0" range="-0.7 0.7"/>
          <geom name="right_hip_pitch_servo" class="servo" pos="0 0 0" size="0.0205 0.0305 0.0205"/>
          <geom name="right_hip_roll_bracket" type="box" size="0.03 0.004 0.03" pos="0 -0.034 0" mass="0.03"/>
          <body name="right_thigh" pos="0 0 0">
            <joint name="right_hip_pitch" axis="0 -1 0" range="-1.4 1.6"/>
            <geom name="right_thigh" class="leg" type="capsule" fromto="0 0 -0.03 0 0 -0.15" size="0.026" mass="0.15"/>
            <geom name="right_knee_servo" class="servo" pos="0 0 -0.165" size="0.0205 0.0305 0.0205"/>
            <body name="right_shank" pos="0 0 -0.19">
              <joint name="right_knee_pitch" axis="0 -1 0" range="-2.2 0.05"/>
              <geom name="right_shank" class="leg" type="capsule" fromto="0 0 -0.03 0 0 -0.13" size="0.025" mass="0.13"/>
              <geom name="right_ankle_pitch_servo" class="servo" pos="0 0 -0.155" size="0.0205 0.0305 0.0205"/>
              <body name="right_ankle_link" pos="0 0 -0.19">
                <joint name="right_ankle_pitch" axis="0 -1 0" range="-1.0 1.0"/>
                <geom name="right_ankle_roll_servo" class="servo" pos="0 0 0" size="0.0305 0.0205 0.0150"/>
                <geom name="right_ankle_bracket" type="box" size="0.03 0.03 0.003" pos="0 0 0.017" mass="0.02"/>
                <site name="right_ankle" pos="0 0 0" size="0.008"/>
                <body name="right_foot" pos="0 0 0">
                  <joint name="right_ankle_roll" axis="1 0 0" range="-0.6 0.6"/>
                  <site name="right_foot_imu" pos="0.01 0 -0.025" size="0.008"/>
                  <geom name="right_sole" class="leg" type="box" size="0.055 0.0425 0.01" pos="0.01 0 -0.031" mass="0.09"/>
                  <geom name="right_toe_servo" class="servo" pos="0.02 0 -0.012" size="0.0305 0.0205 0.0090"/>
                  <geom name="right_pad_heel_in" class="pad" pos="-0.035 0.036 -0.039"/>
                  <geom name="right_pad_heel_out" class="pad" pos="-0.035 -0.036 -0.039"/>
                  <geom name="right_pad_mid_in" class="pad" pos="0.01 0.036 -0.039"/>
                  <geom name="right_pad_mid_out" class="pad" pos="0.01 -0.036 -0.039"/>
                  <geom name="right_pad_ball_in" class="pad" pos="0.055 0.036 -0.039"/>
                  <geom name="right_pad_ball_out" class="pad" pos="0.055 -0.036 -0.039"/>
                  <site name="right_fsr_heel_in" class="pad" pos="-0.035 0.036 -0.039"/>
                  <site name="right_fsr_heel_out" class="pad" pos="-0.035 -0.036 -0.039"/>
                  <site name="right_fsr_mid_in" class="pad" pos="0.01 0.036 -0.039"/>
                  <site name="right_fsr_mid_out" class="pad" pos="0.01 -0.036 -0.039"/>
                  <site name="right_fsr_ball_in" class="pad" pos="0.055 0.036 -0.039"/>
                  <site name="right_fsr_ball_out" class="pad" pos="0.055 -0.036 -0.039"/>
                  <body name="right_toe" pos="0.065 0 -0.031">
                    <joint name="right_toe_pitch" axis="0 -1 0" range="-0.6 0.6"/>
                    <geom name="right_toe" class="leg" type="box" size="0.02 0.0425 0.01" pos="0.02 0 0" mass="0.04"/>
                    <geom name="right_pad_toe" class="pad" pos="0.025 0 -0.008"/>
                    <site name="right_fsr_toe" class="pad" pos="0.025 0 -0.008"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="left_shank" body2="left_foot"/>
    <exclude body1="right_shank" body2="right_foot"/>
    <exclude body1="left_foot" body2="left_toe"/>
    <exclude body1="right_foot" body2="right_toe"/>
  </contact>

  <!-- Position servos in canonical joint order (actuator name = joint name). -->
  <actuator>
    <position class="marta" name="waist_yaw" joint="waist_yaw"/>
    <position class="marta" name="waist_roll" joint="waist_roll"/>
    <position class="marta" name="waist_pitch" joint="waist_pitch"/>
    <position class="marta" name="left_hip_yaw" joint="left_hip_yaw"/>
    <position class="marta" name="left_hip_roll" joint="left_hip_roll"/>
    <position class="marta" name="left_hip_pitch" joint="left_hip_pitch"/>
    <position class="marta" name="left_knee_pitch" joint="left_knee_pitch"/>
    <position class="marta" name="left_ankle_pitch" joint="left_ankle_pitch"/>
    <position class="marta" name="left_ankle_roll" joint="left_ankle_roll"/>
    <position class="marta" name="left_toe_pitch" joint="left_toe_pitch"/>
    <position class="marta" name="right_hip_yaw" joint="right_hip_yaw"/>
    <position class="marta" name="right_hip_roll" joint="right_hip_roll"/>
    <position class="marta" name="right_hip_pitch" joint="right_hip_pitch"/>
    <position class="marta" name="right_knee_pitch" joint="right_knee_pitch"/>
    <position class="marta" name="right_ankle_pitch" joint="right_ankle_pitch"/>
    <position class="marta" name="right_ankle_roll" joint="right_ankle_roll"/>
    <position class="marta" name="right_toe_pitch" joint="right_toe_pitch"/>
    <position class="marta" name="left_shoulder_pitch" joint="left_shoulder_pitch"/>
    <position class="marta" name="left_shoulder_roll" joint="left_shoulder_roll"/>
    <position class="marta" name="left_elbow_pitch" joint="left_elbow_pitch"/>
    <position class="marta" name="right_shoulder_pitch" joint="right_shoulder_pitch"/>
    <position class="marta" name="right_shoulder_roll" joint="right_shoulder_roll"/>
    <position class="marta" name="right_elbow_pitch" joint="right_elbow_pitch"/>
    <position class="ax12" name="neck_yaw" joint="neck_yaw"/>
    <position class="ax12" name="head_pitch" joint="head_pitch"/>
  </actuator>

  <sensor>
    <!-- IMUs (UM7) at chest, pelvis, left foot, right foot: orientations, rate gyros, accelerometers -->
    <framequat name="chest_quat" objtype="site" objname="chest_imu"/>
    <framequat name="pelvis_quat" objtype="site" objname="pelvis_imu"/>
    <framequat name="left_foot_quat" objtype="site" objname="left_foot_imu"/>
    <framequat name="right_foot_quat" objtype="site" objname="right_foot_imu"/>
    <gyro name="chest_gyro" site="chest_imu"/>
    <gyro name="pelvis_gyro" site="pelvis_imu"/>
    <gyro name="left_foot_gyro" site="left_foot_imu"/>
    <gyro name="right_foot_gyro" site="right_foot_imu"/>
    <accelerometer name="chest_acc" site="chest_imu"/>
    <accelerometer name="pelvis_acc" site="pelvis_imu"/>
    <accelerometer name="left_foot_acc" site="left_foot_imu"/>
    <accelerometer name="right_foot_acc" site="right_foot_imu"/>
    <!-- FlexiForce A201 pads, 7 per sole -->
    <touch name="left_fsr_heel_in" site="left_fsr_heel_in"/>
    <touch name="left_fsr_heel_out" site="left_fsr_heel_out"/>
    <touch name="left_fsr_mid_in" site="left_fsr_mid_in"/>
    <touch name="left_fsr_mid_out" site="left_fsr_mid_out"/>
    <touch name="left_fsr_ball_in" site="left_fsr_ball_in"/>
    <touch name="left_fsr_ball_out" site="left_fsr_ball_out"/>
    <touch name="left_fsr_toe" site="left_fsr_toe"/>
    <touch name="right_fsr_heel_in" site="right_fsr_heel_in"/>
    <touch name="right_fsr_heel_out" site="right_fsr_heel_out"/>
    <touch name="right_fsr_mid_in" site="right_fsr_mid_in"/>
    <touch name="right_fsr_mid_out" site="right_fsr_mid_out"/>
    <touch name="right_fsr_ball_in" site="right_fsr_ball_in"/>
    <touch name="right_fsr_ball_out" site="right_fsr_ball_out"/>
    <touch name="right_fsr_toe" site="right_fsr_toe"/>
    <!-- joint encoders (4096 steps/rev; quantised by the Simulator) -->
    <jointpos name="enc_waist_yaw" joint="waist_yaw"/>
    <jointpos name="enc_waist_roll" joint="waist_roll"/>
    <jointpos name="enc_waist_pitch" joint="waist_pitch"/>
    <jointpos name="enc_left_hip_yaw" joint="left_hip_yaw"/>
    <jointpos name="enc_left_hip_roll" joint="left_hip_roll"/>
    <jointpos name="enc_left_hip_pitch" joint="left_hip_pitch"/>
    <jointpos name="enc_left_knee_pitch" joint="left_knee_pitch"/>
    <jointpos name="enc_left_ankle_pitch" joint="left_ankle_pitch"/>
    <jointpos name="enc_left_ankle_roll" joint="left_ankle_roll"/>
    <jointpos name="enc_left_toe_pitch" joint="left_toe_pitch"/>
    <jointpos name="enc_right_hip_yaw" joint="right_hip_yaw"/>
    <jointpos name="enc_right_hip_roll" joint="right_hip_roll"/>
    <jointpos name="enc_right_hip_pitch" joint="right_hip_pitch"/>
    <jointpos name="enc_right_knee_pitch" joint="right_knee_pitch"/>
    <jointpos name="enc_right_ankle_pitch" joint="right_ankle_pitch"/>
    <jointpos name="enc_right_ankle_roll" joint="right_ankle_roll"/>
    <jointpos name="enc_right_toe_pitch" joint="right_toe_pitch"/>
    <jointpos name="enc_left_shoulder_pitch" joint="left_shoulder_pitch"/>
    <jointpos name="enc_left_shoulder_roll" joint="left_shoulder_roll"/>
    <jointpos name="enc_left_elbow_pitch" joint="left_elbow_pitch"/>
    <jointpos name="enc_right_shoulder_pitch" joint="right_shoulder_pitch"/>
    <jointpos name="enc_right_shoulder_roll" joint="right_shoulder_roll"/>
    <jointpos name="enc_right_elbow_pitch" joint="right_elbow_pitch"/>
    <jointpos name="enc_neck_yaw" joint="neck_yaw"/>
    <jointpos name="enc_head_pitch" joint="head_pitch"/>
    <!-- joint velocities (the servo's present-speed register) -->
    <jointvel name="vel_waist_yaw" joint="waist_yaw"/>
    <jointvel name="vel_waist_roll" joint="waist_roll"/>
    <jointvel name="vel_waist_pitch" joint="waist_pitch"/>
    <jointvel name="vel_left_hip_yaw" joint="left_hip_yaw"/>
    <jointvel name="vel_left_hip_roll" joint="left_hip_roll"/>
    <jointvel name="vel_left_hip_pitch" joint="left_hip_pitch"/>
    <jointvel name="vel_left_knee_pitch" joint="left_knee_pitch"/>
    <jointvel name="vel_left_ankle_pitch" joint="left_ankle_pitch"/>
    <jointvel name="vel_left_ankle_roll" joint="left_ankle_roll"/>
    <jointvel name="vel_left_toe_pitch" joint="left_toe_pitch"/>
    <jointvel name="vel_right_hip_yaw" joint="right_hip_yaw"/>
    <jointvel name="vel_right_hip_roll" joint="right_hip_roll"/>
    <jointvel name="vel_right_hip_pitch" joint="right_hip_pitch"/>
    <jointvel name="vel_right_knee_pitch" joint="right_knee_pitch"/>
    <jointvel name="vel_right_ankle_pitch" joint="right_ankle_pitch"/>
    <jointvel name="vel_right_ankle_roll" joint="right_ankle_roll"/>
    <jointvel name="vel_right_toe_pitch" joint="right_toe_pitch"/>
    <jointvel name="vel_left_shoulder_pitch" joint="left_shoulder_pitch"/>
    <jointvel name="vel_left_shoulder_roll" joint="left_shoulder_roll"/>
    <jointvel name="vel_left_elbow_pitch" joint="left_elbow_pitch"/>
    <jointvel name="vel_right_shoulder_pitch" joint="right_shoulder_pitch"/>
    <jointvel name="vel_right_shoulder_roll" joint="right_shoulder_roll"/>
    <jointvel name="vel_right_elbow_pitch" joint="right_elbow_pitch"/>
    <jointvel name="vel_neck_yaw" joint="neck_yaw"/>
    <jointvel name="vel_head_pitch" joint="head_pitch"/>
  </sensor>

  <!-- The standing posture every trial starts from (knees bent, arms at the sides). -->
  <keyframe>
    <key name="home" qpos="0 0 0.46703 1 0 0 0 0 0 0 0 0 0 0.12 0.3 0 -0.12 0.3 0 0 0.12 -0.25 0.13 0 0 0 0 0.12 -0.25 0.13 0 0"
         ctrl="0 0 0 0 0 0.12 -0.25 0.13 0 0 0 0 0.12 -0.25 0.13 0 0 0 0.12 0.3 0 -0.12 0.3 0 0"/>
  </keyframe>
</mujoco>
