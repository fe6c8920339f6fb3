<!--
  KUKA KMR iiwa (KMP 200 omniMove-like base + LBR iiwa 14 R820 + WSG 50-110-like gripper + sensor pole
  with pan-tilt unit + three VDA KLT 3147 kit boxes), written by hand for the kittingbot digital twin.
  Names follow docs/twin.md. Every physical number is sourced or marked as an assumption here or in
  SOURCES.md (same directory); bracketed tags like [S3] refer to the source list there.

  Frames: base origin on the floor at the footprint centre, x forward, z up. All iiwa link frames are
  parallel to the mounting frame at q = 0 (arm straight up); joint axes z, y, z, -y, z, y, z.
  Contact bits: base-fixed geoms contype 2 / conaffinity 1, moving arm/gripper geoms contype 4 /
  conaffinity 3, world and parts default 1 / 1: robot geoms touch the world and parts, the arm touches
  the base, the pole and the kit boxes, and robot geoms of the same class never touch each other.
-->
<mujoco model="kmr_iiwa">
  <compiler angle="radian" autolimits="true"/>

  <!-- 2 ms step, implicitfast (implicit actuator/joint damping), elliptic cones with impratio 10 for
       grasps that do not creep [S10]. -->
  <!-- The twin's one physics setting (also kittingbot.sim.parts.SimOptions, which the world and
       the free gripper apply): elliptic friction cones, impratio 100 and 3 noslip iterations keep
       grasped parts and piled pipes from creeping (measured: docs in sim/parts.py) [S10]. -->
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="100"
          noslip_iterations="3"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>

  <default>
    <default class="kmr">
      <geom contype="0" conaffinity="0" group="1"/>
      <site group="4" size="0.005"/>
      <!-- collision-only geometry of the base-fixed parts (base, link 0, pole, kit boxes) -->
      <default class="col_fixed">
        <geom group="3" contype="2" conaffinity="1" rgba="0.2 0.6 0.2 0.3" friction="0.6 0.005 0.0001"/>
      </default>
      <!-- collision-only geometry of the moving arm and gripper -->
      <default class="col_arm">
        <geom group="3" contype="4" conaffinity="3" rgba="0.2 0.2 0.8 0.3" friction="0.6 0.005 0.0001"/>
      </default>
      <!-- finger pads: rubber-like friction 1.0 (assumption [S7]), condim 4 (torsional friction),
           stiff, nearly hard contact: solref time constant 5 ms >= 2 timesteps, solimp narrow 1 mm -->
      <default class="pad">
        <geom group="3" contype="4" conaffinity="3" condim="4" friction="1.0 0.01 0.0001"
              solref="0.005 1" solimp="0.95 0.99 0.001" priority="1" rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="arm_joint">
        <!-- damping/armature: assumptions (reflected rotor inertia of a ~160:1 harmonic drive with a
             2-4e-5 kg m^2 motor is 0.5-1 kg m^2 [S2, assumption]) -->
        <joint type="hinge" damping="0.5" armature="0.5"/>
        <position inheritrange="1"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="kuka_orange" rgba="1.0 0.42 0.04 1" specular="0.5" shininess="0.4"/>
    <material name="iiwa_grey" rgba="0.82 0.83 0.84 1" specular="0.5" shininess="0.4"/>
    <material name="iiwa_dark" rgba="0.35 0.36 0.38 1" specular="0.3" shininess="0.3"/>
    <material name="base_grey" rgba="0.55 0.56 0.58 1" specular="0.2" shininess="0.2"/>
    <material name="base_top" rgba="0.70 0.71 0.72 1" specular="0.2" shininess="0.2"/>
    <material name="base_dark" rgba="0.18 0.18 0.20 1"/>
    <material name="wheel_black" rgba="0.08 0.08 0.08 1"/>
    <material name="sick_yellow" rgba="0.95 0.75 0.05 1"/>
    <material name="alu" rgba="0.65 0.67 0.70 1" specular="0.6" shininess="0.5"/>
    <material name="camera_black" rgba="0.12 0.12 0.13 1"/>
    <material name="klt_blue" rgba="0.15 0.35 0.65 1" specular="0.2" shininess="0.2"/>
    <material name="schunk_grey" rgba="0.45 0.47 0.50 1" specular="0.5" shininess="0.4"/>
  </asset>

  <worldbody>
    <!-- ================================================================== base (KMP 200-like) -->
    <body name="base" childclass="kmr">
      <!-- planar DoF: slides along world x, y (no rotation precedes them), then yaw about world z -->
      <joint name="base_x" type="slide" axis="1 0 0" damping="0"/>
      <joint name="base_y" type="slide" axis="0 1 0" damping="0"/>
      <joint name="base_yaw" type="hinge" axis="0 0 1" damping="0"/>
      <!-- mass 349.6 kg so that the whole robot weighs 390 kg (approximate public KMR iiwa figure
           [S1]); COM 0.30 m up (assumption: batteries/drives low); inertia of a uniform
           1.08 x 0.63 x 0.60 m box of that mass -->
      <inertial pos="0 0 0.30" mass="349.6" diaginertia="22.05 44.47 45.54"/>
      <!-- collision: chassis 1.08 x 0.63 m footprint [S1], 0.03 m ground clearance (assumption),
           top at 0.70 m [S1] -->
      <geom class="col_fixed" name="base_chassis_col" type="box" size="0.54 0.315 0.335" pos="0 0 0.365"/>
      <!-- visual -->
      <geom name="base_body_vis" type="box" size="0.54 0.315 0.29" pos="0 0 0.40" material="base_grey"/>
      <geom name="base_top_vis" type="box" size="0.535 0.31 0.006" pos="0 0 0.694" material="base_top"/>
      <geom name="base_skirt_vis" type="box" size="0.50 0.28 0.05" pos="0 0 0.06" material="base_dark"/>
      <geom name="base_band_l_vis" type="box" size="0.50 0.002 0.02" pos="0 0.316 0.62" material="kuka_orange"/>
      <geom name="base_band_r_vis" type="box" size="0.50 0.002 0.02" pos="0 -0.316 0.62" material="kuka_orange"/>
      <!-- four Mecanum wheels (visual; the planar joints carry the motion). Radius 0.125 m: assumption -->
      <geom name="wheel_fl_vis" type="cylinder" size="0.125 0.05" pos="0.36 0.25 0.125" zaxis="0 1 0" material="wheel_black"/>
      <geom name="wheel_fr_vis" type="cylinder" size="0.125 0.05" pos="0.36 -0.25 0.125" zaxis="0 1 0" material="wheel_black"/>
      <geom name="wheel_rl_vis" type="cylinder" size="0.125 0.05" pos="-0.36 0.25 0.125" zaxis="0 1 0" material="wheel_black"/>
      <geom name="wheel_rr_vis" type="cylinder" size="0.125 0.05" pos="-0.36 -0.25 0.125" zaxis="0 1 0" material="wheel_black"/>

      <!-- safety laser scanners (SICK S300-like [S5]) on two opposite corners, 0.20 m above the floor,
           each facing outward along the diagonal (yaw +45 deg and -135 deg) so that 2 x 270 deg covers
           360 deg; the optical centre sits 0.02 m outside the chassis corner (assumption) so beams
           along the sides clear the chassis. Housing: cylinder r 0.045 m, 0.11 m tall, set into the
           chassis corner so that no beam of the 270 deg field touches it (S300 is ~0.10 x 0.15 x
           0.11 m [S5]; the rest of it is inside the base). -->
      <site name="laser_front_left" pos="0.5541 0.3291 0.20" euler="0 0 0.7853981633974483"/>
      <site name="laser_rear_right" pos="-0.5541 -0.3291 0.20" euler="0 0 -2.356194490192345"/>
      <geom name="laser_fl_vis" type="cylinder" size="0.045 0.055" pos="0.505 0.28 0.20" material="sick_yellow"/>
      <geom name="laser_rr_vis" type="cylinder" size="0.045 0.055" pos="-0.505 -0.28 0.20" material="sick_yellow"/>

      <!-- ============================================================ LBR iiwa 14 R820 -->
      <!-- mounted on the centre line toward the front, mounting face on the base top (z = 0.70 m);
           x = +0.28 m is an assumption (KMR iiwa arm sits near the front end [S1]) -->
      <body name="iiwa_link_0" pos="0.28 0 0.70">
        <!-- masses/COM/inertias of links 0-7: MuJoCo Menagerie kuka_iiwa_14 model [S3], expressed in the
             link frames used here (rotated, same numbers); total 30.61 kg ~ datasheet "about 30 kg" [S2] -->
        <inertial pos="-0.1 0 0.07" mass="5" diaginertia="0.05 0.06 0.03"/>
        <geom class="col_fixed" name="iiwa_link_0_col" type="cylinder" size="0.11 0.075" pos="0 0 0.075"/>
        <geom name="iiwa_link_0_vis" type="cylinder" size="0.11 0.075" pos="0 0 0.075" material="iiwa_grey"/>
        <geom name="iiwa_link_0_ring_vis" type="cylinder" size="0.112 0.008" pos="0 0 0.01" material="iiwa_dark"/>
        <!-- kinematics: A1 at 0.1575 m, A2 at 0.360 m above the mount [S2, S3] -->
        <body name="iiwa_link_1" pos="0 0 0.1575" gravcomp="1">
          <inertial pos="0 -0.03 0.12" mass="5.76" diaginertia="0.0333 0.033 0.0123"/>
          <joint name="iiwa_joint_1" class="arm_joint" axis="0 0 1" range="-2.9670597283903604 2.9670597283903604"
                 actuatorfrcrange="-320 320" actuatorgravcomp="true" damping="1.0" armature="1.0"/>
          <geom class="col_arm" name="iiwa_link_1_col" type="capsule" size="0.08" fromto="0 0 0.045 0 -0.01 0.20"/>
          <geom name="iiwa_link_1_vis" type="capsule" size="0.08" fromto="0 0 0.045 0 -0.01 0.17" material="iiwa_grey"/>
          <geom name="iiwa_a2_vis" type="cylinder" size="0.085 0.07" pos="0 0 0.2025" zaxis="0 1 0" material="iiwa_grey"/>
          <body name="iiwa_link_2" pos="0 0 0.2025" gravcomp="1">
            <inertial pos="-0.0003 0.042 0.059" mass="6.35" diaginertia="0.0305 0.011 0.0304"/>
            <joint name="iiwa_joint_2" class="arm_joint" axis="0 1 0" range="-2.0943951023931953 2.0943951023931953"
                   actuatorfrcrange="-320 320" actuatorgravcomp="true" damping="1.0" armature="1.0"/>
            <geom class="col_arm" name="iiwa_link_2_col" type="capsule" size="0.075" fromto="0 0.01 0.06 0 0 0.19"/>
            <geom name="iiwa_link_2_vis" type="capsule" size="0.072" fromto="0 0.01 0.06 0 0 0.17" material="kuka_orange"/>
            <geom name="iiwa_link_2_hub_vis" type="cylinder" size="0.086 0.06" zaxis="0 1 0" material="kuka_orange"/>
            <!-- A2 to A4: 0.420 m [S2] = 0.2045 (to A3 frame) + 0.2155 [S3] -->
            <body name="iiwa_link_3" pos="0 0 0.2045" gravcomp="1">
              <inertial pos="0 0.03 0.13" mass="3.5" diaginertia="0.025 0.0238 0.0076"/>
              <joint name="iiwa_joint_3" class="arm_joint" axis="0 0 1" range="-2.9670597283903604 2.9670597283903604"
                     actuatorfrcrange="-176 176" actuatorgravcomp="true"/>
              <geom class="col_arm" name="iiwa_link_3_col" type="capsule" size="0.07" fromto="0 0 0.03 0 0.02 0.16"/>
              <geom name="iiwa_link_3_vis" type="capsule" size="0.068" fromto="0 0 0.02 0 0.02 0.15" material="iiwa_grey"/>
              <geom name="iiwa_link_3_band_vis" type="cylinder" size="0.07 0.008" pos="0 0 0.02" material="iiwa_dark"/>
              <geom name="iiwa_a4_vis" type="cylinder" size="0.075 0.065" pos="0 0 0.2155" zaxis="0 1 0" material="iiwa_grey"/>
              <body name="iiwa_link_4" pos="0 0 0.2155" gravcomp="1">
                <inertial pos="0 -0.034 0.067" mass="3.5" diaginertia="0.017 0.006 0.0164"/>
                <!-- A4 axis is -y so that positive A4 bends the elbow the same way as on the real arm [S3] -->
                <joint name="iiwa_joint_4" class="arm_joint" axis="0 -1 0" range="-2.0943951023931953 2.0943951023931953"
                       actuatorfrcrange="-176 176" actuatorgravcomp="true"/>
                <geom class="col_arm" name="iiwa_link_4_col" type="capsule" size="0.07" fromto="0 -0.01 0.06 0 0 0.17"/>
                <geom name="iiwa_link_4_vis" type="capsule" size="0.066" fromto="0 -0.01 0.06 0 0 0.15" material="kuka_orange"/>
                <geom name="iiwa_link_4_hub_vis" type="cylinder" size="0.077 0.055" zaxis="0 1 0" material="kuka_orange"/>
                <!-- A4 to A6: 0.400 m [S2] = 0.1845 + 0.2155 [S3] -->
                <body name="iiwa_link_5" pos="0 0 0.1845" gravcomp="1">
                  <inertial pos="-0.0001 -0.021 0.076" mass="3.5" diaginertia="0.01 0.0087 0.00449"/>
                  <joint name="iiwa_joint_5" class="arm_joint" axis="0 0 1" range="-2.9670597283903604 2.9670597283903604"
                         actuatorfrcrange="-110 110" actuatorgravcomp="true" damping="0.2" armature="0.2"/>
                  <geom class="col_arm" name="iiwa_link_5_col" type="capsule" size="0.065" fromto="0 0 0.03 0 -0.015 0.16"/>
                  <geom name="iiwa_link_5_vis" type="capsule" size="0.062" fromto="0 0 0.02 0 -0.015 0.15" material="iiwa_grey"/>
                  <geom name="iiwa_link_5_band_vis" type="cylinder" size="0.065 0.008" pos="0 0 0.02" material="iiwa_dark"/>
                  <geom name="iiwa_a6_vis" type="cylinder" size="0.066 0.06" pos="0 0 0.2155" zaxis="0 1 0" material="iiwa_grey"/>
                  <body name="iiwa_link_6" pos="0 0 0.2155" gravcomp="1">
                    <inertial pos="0 0.0004 0.0006" mass="1.8" diaginertia="0.0049 0.0036 0.0047"/>
                    <joint name="iiwa_joint_6" class="arm_joint" axis="0 1 0" range="-2.0943951023931953 2.0943951023931953"
                           actuatorfrcrange="-40 40" actuatorgravcomp="true" damping="0.2" armature="0.1"/>
                    <geom class="col_arm" name="iiwa_link_6_col" type="capsule" size="0.065" fromto="0 0 -0.01 0 0 0.06"/>
                    <geom name="iiwa_link_6_vis" type="capsule" size="0.062" fromto="0 0 0 0 0 0.05" material="kuka_orange"/>
                    <geom name="iiwa_link_6_hub_vis" type="cylinder" size="0.068 0.05" zaxis="0 1 0" material="kuka_orange"/>
                    <!-- A6 to flange: 0.126 m [S2] = 0.081 (to A7 frame) + 0.045 [S3] -->
                    <body name="iiwa_link_7" pos="0 0 0.081" gravcomp="1">
                      <inertial pos="0 0 0.02" mass="1.2" diaginertia="0.001 0.001 0.001"/>
                      <joint name="iiwa_joint_7" class="arm_joint" axis="0 0 1" range="-3.0543261909900763 3.0543261909900763"
                             actuatorfrcrange="-40 40" actuatorgravcomp="true" damping="0.1" armature="0.1"/>
                      <geom class="col_arm" name="iiwa_link_7_col" type="cylinder" size="0.05 0.0225" pos="0 0 0.0225"/>
                      <geom name="iiwa_link_7_vis" type="cylinder" size="0.05 0.0225" pos="0 0 0.0225" material="iiwa_grey"/>
                      <geom name="iiwa_flange_vis" type="cylinder" size="0.0315 0.002" pos="0 0 0.043" material="alu"/>
                      <!-- media flange face, z out of the arm: 1.306 m above the mount at q = 0 -->
                      <site name="flange" pos="0 0 0.045"/>

                      <!-- ============================ gripper after the Schunk WSG 50-110 [S4] -->
                      <!-- body frame = flange frame, z = approach direction. Mass 1.2 kg [S4] = housing +
                           adapter 1.0 kg + 2 x 0.1 kg fingers (split: assumption). Housing ~146 x 50 x
                           72 mm (approximate WSG 50 outline [S4]); 12 mm ISO adapter plate (assumption). -->
                      <body name="gripper" pos="0 0 0.045" gravcomp="1">
                        <inertial pos="0 0 0.05" mass="1.0" diaginertia="0.0022 0.0005 0.0022"/>
                        <geom class="col_arm" name="gripper_housing_col" type="box" size="0.025 0.073 0.036" pos="0 0 0.048"/>
                        <geom name="gripper_adapter_vis" type="cylinder" size="0.04 0.006" pos="0 0 0.006" material="alu"/>
                        <geom name="gripper_housing_vis" type="box" size="0.025 0.073 0.036" pos="0 0 0.048" material="schunk_grey"/>
                        <!-- wrist RGB-D camera (Intel RealSense D405-like [S6], housing 42 x 42 x 23 mm)
                             on the housing's +x face, looking along the approach direction (+z): camera
                             -z = gripper +z, image right = gripper +y (finger stroke), image up = +x -->
                        <geom name="wrist_cam_vis" type="box" size="0.0115 0.021 0.021" pos="0.0365 0 0.062" material="camera_black"/>
                        <geom class="col_arm" name="wrist_cam_col" type="box" size="0.0115 0.021 0.021" pos="0.0365 0 0.062"/>
                        <camera name="wrist_rgbd" pos="0.0365 0 0.0835" xyaxes="0 1 0 1 0 0"
                                resolution="640 480" sensorsize="0.00192 0.00144"
                                focalpixel="426.564 426.564" principalpixel="0 0"/>
                        <!-- TCP: midway between the pad centres (pads span z 0.134-0.174 in this frame) -->
                        <site name="tcp" pos="0 0 0.154" group="4"/>
                        <!-- fingers: slide along +y / -y; q = 0 closed (pads touch), 0.055 m each = 110 mm
                             stroke [S4]; opening width = q_left + q_right -->
                        <body name="finger_left" pos="0 0 0.084" gravcomp="1">
                          <inertial pos="0 0.012 0.045" mass="0.1" diaginertia="7e-5 7e-5 1e-5"/>
                          <!-- armature 0.1 kg: reflected inertia of the WSG belt drive (assumption) -->
                          <joint name="finger_left" type="slide" axis="0 1 0" range="0 0.055" damping="1" armature="0.1"/>
                          <geom name="finger_left_jaw_vis" type="box" size="0.014 0.014 0.01" pos="0 0.018 0.01" material="alu"/>
                          <geom name="finger_left_plate_vis" type="box" size="0.012 0.005 0.045" pos="0 0.009 0.045" material="alu"/>
                          <geom class="col_arm" name="finger_left_plate_col" type="box" size="0.012 0.005 0.045" pos="0 0.009 0.045"/>
                          <geom class="pad" name="finger_left_pad" type="box" size="0.012 0.002 0.02" pos="0 0.002 0.07"/>
                          <geom name="finger_left_pad_vis" type="box" size="0.012 0.002 0.02" pos="0 0.002 0.07" material="wheel_black"/>
                        </body>
                        <body name="finger_right" pos="0 0 0.084" gravcomp="1">
                          <inertial pos="0 -0.012 0.045" mass="0.1" diaginertia="7e-5 7e-5 1e-5"/>
                          <joint name="finger_right" type="slide" axis="0 -1 0" range="0 0.055" damping="1" armature="0.1"/>
                          <geom name="finger_right_jaw_vis" type="box" size="0.014 0.014 0.01" pos="0 -0.018 0.01" material="alu"/>
                          <geom name="finger_right_plate_vis" type="box" size="0.012 0.005 0.045" pos="0 -0.009 0.045" material="alu"/>
                          <geom class="col_arm" name="finger_right_plate_col" type="box" size="0.012 0.005 0.045" pos="0 -0.009 0.045"/>
                          <geom class="pad" name="finger_right_pad" type="box" size="0.012 0.002 0.02" pos="0 -0.002 0.07"/>
                          <geom name="finger_right_pad_vis" type="box" size="0.012 0.002 0.02" pos="0 -0.002 0.07" material="wheel_black"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- ======================================================= sensor pole + PTU + PTSS -->
      <!-- pole at the rear right, 0.25 m right of the centre line so the PTSS sees past the arm (assumption);
           0.08 m aluminium profile, 0.80 m tall (assumption: camera at ~1.60 m, within the 1.5-1.7 m
           of the brief), 6 kg incl. cabling (assumption) -->
      <body name="pole" pos="-0.47 -0.25 0.70">
        <inertial pos="0 0 0.40" mass="6.0" diaginertia="0.33 0.33 0.005"/>
        <geom class="col_fixed" name="pole_col" type="box" size="0.04 0.04 0.40" pos="0 0 0.40"/>
        <geom name="pole_vis" type="box" size="0.04 0.04 0.40" pos="0 0 0.40" material="alu"/>
        <geom name="pole_foot_vis" type="box" size="0.07 0.07 0.008" pos="0 0 0.008" material="base_dark"/>
        <!-- pan-tilt unit (FLIR PTU-D46-like, 1.4 kg total [S8]; pan/tilt split 0.9/0.5 kg assumption) -->
        <body name="ptu_pan_link" pos="0 0 0.80" gravcomp="1">
          <inertial pos="0 0 0.035" mass="0.9" diaginertia="0.0008 0.0008 0.0006"/>
          <joint name="ptu_pan" type="hinge" axis="0 0 1" range="-2.9670597283903604 2.9670597283903604"
                 damping="0.05" armature="0.02" actuatorfrcrange="-6 6"/>
          <geom name="ptu_pan_vis" type="box" size="0.04 0.04 0.035" pos="0 0 0.035" material="camera_black"/>
          <geom class="col_arm" name="ptu_pan_col" type="box" size="0.04 0.04 0.035" pos="0 0 0.035"/>
          <!-- tilt about +y: positive tilt turns the view (+x) downward -->
          <body name="ptu_tilt_link" pos="0 0 0.085" gravcomp="1">
            <inertial pos="0.01 0 0.015" mass="0.5" diaginertia="0.0006 0.0004 0.0006"/>
            <joint name="ptu_tilt" type="hinge" axis="0 1 0" range="-0.5235987755982988 1.5707963267948966"
                   damping="0.05" armature="0.02" actuatorfrcrange="-6 6"/>
            <geom name="ptu_tilt_vis" type="box" size="0.03 0.05 0.012" pos="0 0 0" material="iiwa_dark"/>
            <!-- RGB-D camera: Intel RealSense D435-like, 90 x 25 x 25 mm [S6] -->
            <geom name="ptss_cam_vis" type="box" size="0.0125 0.045 0.0125" pos="0.01 0 0.025" material="camera_black"/>
            <geom class="col_arm" name="ptss_cam_col" type="box" size="0.0125 0.045 0.0125" pos="0.01 0 0.025"/>
            <!-- looks along +x of ptu_tilt_link: camera -z = +x, image up = +z, image right = -y -->
            <camera name="ptss_rgbd" pos="0.0225 0 0.025" xyaxes="0 -1 0 0 0 1"
                    resolution="640 480" sensorsize="0.00192 0.00144"
                    focalpixel="612.405334472656 610.648681640625" principalpixel="5.24853515625 1.722442626953"/>
          </body>
        </body>
      </body>

      <!-- ==================================================== kit storage: 3 x VDA KLT 3147 [S9] -->
      <!-- outer 297 x 198 x 147 mm, inner 243 x 162 mm at the rim; body frame at the centre of the rim's
           top face (as for the supermarket containers), x along the length. Boxes stand side by side across
           the base between the arm and the pole (x centre -0.19 m, 7 mm gaps: assumption). Inner floor
           12 mm above the bottom, 0.4 kg each (assumptions). Walls: 27 mm end walls, 18 mm side walls so
           that the rim opening matches the inner size. -->
      <body name="kit_box_1" pos="-0.19 0.205 0.847">
        <inertial pos="0 0 -0.08" mass="0.4" diaginertia="0.004 0.005 0.006"/>
        <geom class="col_fixed" type="box" size="0.1485 0.099 0.006" pos="0 0 -0.141"/>
        <geom class="col_fixed" type="box" size="0.0135 0.099 0.0735" pos="0.135 0 -0.0735"/>
        <geom class="col_fixed" type="box" size="0.0135 0.099 0.0735" pos="-0.135 0 -0.0735"/>
        <geom class="col_fixed" type="box" size="0.1215 0.009 0.0735" pos="0 0.09 -0.0735"/>
        <geom class="col_fixed" type="box" size="0.1215 0.009 0.0735" pos="0 -0.09 -0.0735"/>
        <geom type="box" size="0.1485 0.099 0.006" pos="0 0 -0.141" material="klt_blue"/>
        <geom type="box" size="0.0135 0.099 0.0735" pos="0.135 0 -0.0735" material="klt_blue"/>
        <geom type="box" size="0.0135 0.099 0.0735" pos="-0.135 0 -0.0735" material="klt_blue"/>
        <geom type="box" size="0.1215 0.009 0.0735" pos="0 0.09 -0.0735" material="klt_blue"/>
        <geom type="box" size="0.1215 0.009 0.0735" pos="0 -0.09 -0.0735" material="klt_blue"/>
        <site name="kit_slot_1" pos="0 0 -0.135"/>
      </body>
      <body name="kit_box_2" pos="-0.19 0 0.847">
        <inertial pos="0 0 -0.08" mass="0.4" diaginertia="0.004 0.005 0.006"/>
        <geom class="col_fixed" type="box" size="0.1485 0.099 0.006" pos="0 0 -0.141"/>
        <geom class="col_fixed" type="box" size="0.0135 0.099 0.0735" pos="0.135 0 -0.0735"/>
        <geom class="col_fixed" type="box" size="0.0135 0.099 0.0735" pos="-0.135 0 -0.0735"/>
        <geom class="col_fixed" type="box" size="0.1215 0.009 0.0735" pos="0 0.09 -0.0735"/>
        <geom class="col_fixed" type="box" size="0.1215 0.009 0.0735" pos="0 -0.09 -0.0735"/>
        <geom type="box" size="0.1485 0.099 0.006" pos="0 0 -0.141" material="klt_blue"/>
        <geom type="box" size="0.0135 0.099 0.0735" pos="0.135 0 -0.0735" material="klt_blue"/>
        <geom type="box" size="0.0135 0.099 0.0735" pos="-0.135 0 -0.0735" material="klt_blue"/>
        <geom type="box" size="0.1215 0.009 0.0735" pos="0 0.09 -0.0735" material="klt_blue"/>
        <geom type="box" size="0.1215 0.009 0.0735" pos="0 -0.09 -0.0735" material="klt_blue"/>
        <site name="kit_slot_2" pos="0 0 -0.135"/>
      </body>
      <body name="kit_box_3" pos="-0.19 -0.205 0.847">
        <inertial pos="0 0 -0.08" mass="0.4" diaginertia="0.004 0.005 0.006"/>
        <geom class="col_fixed" type="box" size="0.1485 0.099 0.006" pos="0 0 -0.141"/>
        <geom class="col_fixed" type="box" size="0.0135 0.099 0.0735" pos="0.135 0 -0.0735"/>
        <geom class="col_fixed" type="box" size="0.0135 0.099 0.0735" pos="-0.135 0 -0.0735"/>
        <geom class="col_fixed" type="box" size="0.1215 0.009 0.0735" pos="0 0.09 -0.0735"/>
        <geom class="col_fixed" type="box" size="0.1215 0.009 0.0735" pos="0 -0.09 -0.0735"/>
        <geom type="box" size="0.1485 0.099 0.006" pos="0 0 -0.141" material="klt_blue"/>
        <geom type="box" size="0.0135 0.099 0.0735" pos="0.135 0 -0.0735" material="klt_blue"/>
        <geom type="box" size="0.0135 0.099 0.0735" pos="-0.135 0 -0.0735" material="klt_blue"/>
        <geom type="box" size="0.1215 0.009 0.0735" pos="0 0.09 -0.0735" material="klt_blue"/>
        <geom type="box" size="0.1215 0.009 0.0735" pos="0 -0.09 -0.0735" material="klt_blue"/>
        <site name="kit_slot_3" pos="0 0 -0.135"/>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- link 1 sits on the base top; link 2 swings close to it: not real contacts -->
    <exclude body1="base" body2="iiwa_link_1"/>
    <exclude body1="iiwa_link_0" body2="iiwa_link_2"/>
    <!-- the PTU's moving parts sit on the pole -->
    <exclude body1="pole" body2="ptu_tilt_link"/>
  </contact>

  <tendon>
    <!-- opening width of the gripper (m) = left + right finger travel -->
    <fixed name="gripper_width">
      <joint joint="finger_left" coef="1"/>
      <joint joint="finger_right" coef="1"/>
    </fixed>
  </tendon>

  <equality>
    <!-- the WSG fingers move symmetrically (one drive, belt coupling [S4]) -->
    <joint name="finger_coupling" joint1="finger_right" joint2="finger_left" polycoef="0 1 0 0 0"
           solref="0.005 1"/>
  </equality>

  <actuator>
    <!-- base: velocity servos on world-frame joint velocities; kv = m / tau with tau = 20 ms
         (m = 390 kg, Izz = 56 kg m^2 incl. arm), force limits 1500 N / 600 N m: below the traction
         limit 0.4 x 390 kg x 9.81 m/s^2 = 1530 N of Mecanum wheels on a factory floor (assumption) -->
    <velocity name="base_vx" joint="base_x" kv="19500" forcerange="-1500 1500" ctrlrange="-1 1"/>
    <velocity name="base_vy" joint="base_y" kv="19500" forcerange="-1500 1500" ctrlrange="-1 1"/>
    <velocity name="base_wz" joint="base_yaw" kv="2800" forcerange="-600 600" ctrlrange="-1 1"/>

    <!-- arm: joint position servos, ctrl = target angle (rad), ctrlrange = joint range. kp from a
         closed-loop bandwidth of 30 rad/s (A1-A4) / 40 rad/s (A5-A7) on the joint-space inertia at a
         typical working pose (M_ii incl. armature), kv = 2 sqrt(kp M_ii) (critical damping); see
         SOURCES.md. Torque limits = datasheet via actuatorfrcrange on the joints [S2]. -->
    <position name="iiwa_act_1" joint="iiwa_joint_1" class="arm_joint" kp="3600" kv="240"/>
    <position name="iiwa_act_2" joint="iiwa_joint_2" class="arm_joint" kp="4300" kv="290"/>
    <position name="iiwa_act_3" joint="iiwa_joint_3" class="arm_joint" kp="1500" kv="100"/>
    <position name="iiwa_act_4" joint="iiwa_joint_4" class="arm_joint" kp="1500" kv="100"/>
    <position name="iiwa_act_5" joint="iiwa_joint_5" class="arm_joint" kp="400" kv="20"/>
    <position name="iiwa_act_6" joint="iiwa_joint_6" class="arm_joint" kp="260" kv="13"/>
    <position name="iiwa_act_7" joint="iiwa_joint_7" class="arm_joint" kp="165" kv="8"/>

    <!-- gripper: position servo on the opening width (ctrl in m, 0 ... 0.110), force limited to the
         WSG 50 maximum 80 N [S4]; kp = 8000 N/m saturates 80 N at 10 mm squeeze, kv ~ critical on the
         0.1 kg effective width inertia. The sim sets the grip force (5-80 N) by lowering forcerange. -->
    <position name="gripper" tendon="gripper_width" kp="8000" kv="60" ctrlrange="0 0.11" forcerange="-80 80"/>

    <!-- PTU: position servos (ctrl in rad); over-damped, tau ~ 0.1 s (assumption) -->
    <position name="ptu_pan" joint="ptu_pan" kp="20" kv="2" inheritrange="1"/>
    <position name="ptu_tilt" joint="ptu_tilt" kp="20" kv="2" inheritrange="1"/>
  </actuator>
</mujoco>
