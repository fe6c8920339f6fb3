# The KUKA KMR iiwa of the twin: a KMP 200 omniMove base, an LBR iiwa 14 R820 arm with a
# WSG 50-like gripper, a pan-tilt sensor pole (PTSS) with an RGB-D camera, a wrist RGB-D camera,
# two S300-like laser scanners and three kit boxes. Tags [S…] are the sources in SOURCES.md
# beside this file; "assumption" marks a number picked to be plausible. Names (bodies, joints,
# sites, cameras, actuators) are the MJCF's, listed in docs/twin.md.
name: kmr_iiwa
description: KUKA KMR iiwa (KMP 200 omniMove base, LBR iiwa 14 R820) as in the paper
model: kmr_iiwa.xml

base:
  body: base
  joints: [base_x, base_y, base_yaw]        # planar DoF: slides along world x, y; hinge about z
  actuators: [base_vx, base_vy, base_wz]    # world-frame joint velocity servos (m/s, rad/s)
  footprint_m: [1.08, 0.63]                 # [S1]
  height_m: 0.70                            # base top [S1]
  mass_kg: 390.0                            # the whole robot [S1]
  max_speed_mps: 0.8                        # assumption: under 1 m/s (REFERENCE.md)
  max_yaw_rate_radps: 0.5                   # assumption
  max_accel_mps2: 0.5                       # assumption
  max_yaw_accel_radps2: 0.5                 # assumption
  odometry: kmp200                          # Mecanum wheel odometry drift (sensors.odometry)

arm:
  model: KUKA LBR iiwa 14 R820
  root: base                                # the planning chain starts at this body
  tip: tcp                                  # ... and ends at this site (or body)
  flange: flange
  mount_in_base_m: [0.28, 0.0, 0.70]        # iiwa_link_0 in base, parallel to it (assumption)
  bodies: [iiwa_link_0, iiwa_link_1, iiwa_link_2, iiwa_link_3, iiwa_link_4, iiwa_link_5,
           iiwa_link_6, iiwa_link_7]
  time_to_max_speed_s: 0.5                  # assumption: a_max = v_max / 0.5 s per joint
  encoders: iiwa                            # joint encoder model (sensors.encoders)
  joints:                                   # datasheet A1…A7 [S2]; position servos, gravcomp
    - {name: iiwa_joint_1, actuator: iiwa_act_1, range_deg: [-170, 170], max_speed_degps: 85, max_torque_nm: 320}
    - {name: iiwa_joint_2, actuator: iiwa_act_2, range_deg: [-120, 120], max_speed_degps: 85, max_torque_nm: 320}
    - {name: iiwa_joint_3, actuator: iiwa_act_3, range_deg: [-170, 170], max_speed_degps: 100, max_torque_nm: 176}
    - {name: iiwa_joint_4, actuator: iiwa_act_4, range_deg: [-120, 120], max_speed_degps: 75, max_torque_nm: 176}
    - {name: iiwa_joint_5, actuator: iiwa_act_5, range_deg: [-170, 170], max_speed_degps: 130, max_torque_nm: 110}
    - {name: iiwa_joint_6, actuator: iiwa_act_6, range_deg: [-120, 120], max_speed_degps: 135, max_torque_nm: 40}
    - {name: iiwa_joint_7, actuator: iiwa_act_7, range_deg: [-175, 175], max_speed_degps: 135, max_torque_nm: 40}
  poses_deg:
    home: [0, 0, 0, -90, 0, 90, 0]          # MuJoCo Menagerie kuka_iiwa_14 "home" keyframe
    tuck: [165, 0, 0, -90, 0, 90, 0]        # over the base, inside the footprint, for driving

gripper:
  model: Schunk WSG 50-110 (after)
  body: gripper
  actuator: gripper
  finger_joints: [finger_left, finger_right]
  stroke_m: 0.110                           # full opening [S4]
  max_force_n: 80.0                         # [S4]
  min_force_n: 5.0                          # [S4]
  max_speed_mps: 0.42                       # of the opening [S4]
  tcp_from_flange_m: 0.154                  # TCP past the flange along the approach axis
  mass_kg: 1.2                              # [S4]

ptu:
  joints: [ptu_pan, ptu_tilt]               # pan about z, tilt about y (positive looks down);
  range_deg: [[-170, 170], [-30, 90]]       # actuators share the names; ranges, speeds and
  max_speed_radps: [1.0, 1.0]               # torques are assumptions of a PTU-D46-class
  max_torque_nm: [6.0, 6.0]                 # unit [S8]
  encoders: ptu

cameras:
  - name: ptss_rgbd                         # the scene camera on the pan-tilt unit
    role: scene
    body: ptu_tilt_link
    model: Intel RealSense D435 (depth aligned to colour)
    width: 640                              # colour intrinsics of a D435 at 640×480 [S6a]
    height: 480
    fx: 612.405334472656
    fy: 610.648681640625
    cx: 314.25146484375
    cy: 237.777557373047
    depth_min_m: 0.3                        # ideal range [S6c]
    depth_max_m: 3.0
    noise: ptss                             # sensors.depth_noise model of this camera
  - name: wrist_rgbd                        # the camera at the wrist, looking along the fingers
    role: wrist
    body: gripper
    model: Intel RealSense D405
    width: 640                              # rectified f of the 848×480 stream [S6b], cropped to
    height: 480                             # 640×480 with a centred principal point (assumption)
    fx: 426.564
    fy: 426.564
    cx: 319.5
    cy: 239.5
    depth_min_m: 0.07                       # ideal range 7–50 cm [S6d]
    depth_max_m: 0.5
    noise: wrist

lasers:
  model: sick_s300                          # S300 Expert: 270°, 0.5°, 80 ms, 30 m [S5]
  sites: [laser_front_left, laser_rear_right]

kit:
  boxes: [kit_box_1, kit_box_2, kit_box_3]  # one compartment each, on the base's top
  slots: [kit_slot_1, kit_slot_2, kit_slot_3]   # sites at each box's inner floor centre
  outer_m: [0.297, 0.198, 0.147]            # VDA KLT 3147 [S9]
  inner_m: [0.243, 0.162]                   # at the rim [S9]
  floor_below_rim_m: 0.135                  # 12 mm floor (assumption)
