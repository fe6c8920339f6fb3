# The EuRoC showcase of the paper (Fig. 6): a 10 × 5 m automotive supermarket with Engine Support 1
# on table 1 and Engine Support 2 and the Engine Pipe on table 2, on the opposite side; the robot
# starts in the middle. Units: m, s, Hz, degrees (fields ending _deg). Reference of every field:
# kittingbot.config.schema_reference().
name: showcase
description: >-
  The paper's Fig. 6 supermarket: ES1 on table 1 (x = -4.3 m), ES2 and the pipe on table 2
  (x = +4.3 m), the robot in the middle, one person walking the room and one reaching into the
  ES1 container, then leaves.
seed: 0

room:
  size_m: [10.0, 5.0]
  wall_height_m: 2.0
  wall_thickness_m: 0.1

tables:
  # Length along world y (yaw ±90°), so the table frame's -y side faces the room centre.
  - name: table1
    centre_m: [-4.3, 0.0]
    yaw_deg: 90.0
    size_m: [1.6, 0.8, 0.78]
  - name: table2
    centre_m: [4.3, 0.0]
    yaw_deg: -90.0
    size_m: [1.6, 0.8, 0.78]

containers:
  - name: es1_box
    model: RL-KLT 6147
    table: table1
    offset_m: [0.0, -0.1]
    yaw_deg: 0.0
    part: {kind: es1, count: 6}
    insert: {slots: 6, pitch_m: 0.08}
    jitter: {position_m: 0.03, yaw_deg: 3.0}
  - name: es2_box
    model: RL-KLT 6147
    table: table2
    offset_m: [-0.38, -0.1]
    yaw_deg: 0.0
    # ES2's 55 mm flange needs a wider pitch than ES1's 40 mm so that the fingers (14 mm) fit
    # beside each part: 5 slots at 100 mm (measured with the grasp suite: 6 at 80 mm left no
    # room in 14 of 50 seeds).
    part: {kind: es2, count: 5}
    insert: {slots: 5, pitch_m: 0.10}
    jitter: {position_m: 0.03, yaw_deg: 3.0}
  - name: pipe_box
    model: RL-KLT 6147
    table: table2
    offset_m: [0.38, -0.1]
    yaw_deg: 0.0
    part: {kind: pipe, count: 6}
    jitter: {position_m: 0.03, yaw_deg: 3.0}

robot:
  start: {x_m: 0.0, y_m: 0.0, yaw_deg: 180.0}
  arm_deg: [0.0, 0.0, 0.0, -90.0, 0.0, 90.0, 0.0]
  ptu: {pan_deg: 0.0, tilt_deg: 0.0}

kit:
  compartments:
    - {slot: 1, part: es1}
    - {slot: 2, part: es2}
    - {slot: 3, part: pipe}

workers:
  # Walks back and forth along the -y side of the room, clear of the tables.
  - name: walker
    path_m: [[-3.0, -1.8], [3.0, -1.8]]
    speed_mps: 1.0
    loop: true
    start_delay_s: 0.0
  # Comes to table 1 from the +y side, reaches into the ES1 container next to the robot, leaves.
  - name: picker
    path_m: [[-1.0, 2.0], [-3.6, 0.75]]
    speed_mps: 0.8
    loop: false
    start_delay_s: 20.0
    reach: {container: es1_box, at_s: 30.0, duration_s: 8.0, then_leave: true}

sensors:
  noise: true
  ptss_rate_hz: 10.0
  wrist_rate_hz: 10.0
  laser_rate_hz: 12.5

sim:
  # 2 ms: the gripper pads' contacts (solref 5 ms) need >= 2 timesteps. With the parts asleep a
  # robot step costs ~35-50 us and the control tick's Python ~250 us, so 4 ms with 125 Hz control
  # (25 % more ticks) is no faster (measured 13.1x vs 14.7x CPU real-time factor).
  timestep_s: 0.002
  control_rate_hz: 100.0
  realtime: false
