# Test floor A (unseen in training): a T-junction, a long east-west hall with a stem corridor
# running south, rooms of different depths on both sides and a large lab. All doors 0.9 m.
name: test_A
split: test
description: T-shaped corridors (15 x 2 m hall, 6 x 2 m stem), six rooms and a lab, 0.9 m doors, 195 m2.
wall_thickness: 0.12
ceiling_height: 2.6
door_height: 2.1
rooms:
  - {id: hall, kind: corridor, rect: [0, 6, 15, 8]}
  - {id: stem, kind: corridor, rect: [6.5, 0, 8.5, 6]}
  - {id: office_n1, kind: room, rect: [0, 8, 4, 13]}
  - {id: office_n2, kind: room, rect: [4, 8, 9, 13]}
  - {id: meeting, kind: room, rect: [9, 8, 15, 13]}
  - {id: office_w1, kind: room, rect: [0, 3, 6.5, 6]}
  - {id: office_w2, kind: room, rect: [0, 0, 6.5, 3]}
  - {id: lab, kind: room, rect: [8.5, 0, 15, 6]}
doors:
  - {id: d_stem, rooms: [hall, stem], center: [7.5, 6], width: 0.9}
  - {id: d_office_n1, rooms: [office_n1, hall], center: [2.0, 8], width: 0.9}
  - {id: d_office_n2, rooms: [office_n2, hall], center: [6.5, 8], width: 0.9}
  - {id: d_meeting, rooms: [meeting, hall], center: [11.0, 8], width: 0.9}
  - {id: d_office_n2_meeting, rooms: [office_n2, meeting], center: [9, 11.5], width: 0.9}
  - {id: d_office_w1, rooms: [office_w1, hall], center: [3.0, 6], width: 0.9}
  - {id: d_office_w2, rooms: [office_w2, stem], center: [6.5, 1.5], width: 0.9}
  - {id: d_lab_stem, rooms: [lab, stem], center: [8.5, 3.0], width: 0.9}
  - {id: d_lab_hall, rooms: [lab, hall], center: [13.5, 6], width: 0.9}
furniture:
  - {id: desk_n1a, room: office_n1, rect: [0.1, 12.15, 1.7, 12.9], height: 0.75}
  - {id: desk_n1b, room: office_n1, rect: [3.15, 10.2, 3.9, 11.8], height: 0.75}
  - {id: shelf_n1, room: office_n1, rect: [0.1, 9.0, 0.55, 11.0], height: 1.9}
  - {id: desk_n2a, room: office_n2, rect: [4.6, 12.1, 6.2, 12.9], height: 0.75}
  - {id: desk_n2b, room: office_n2, rect: [6.6, 12.1, 8.2, 12.9], height: 0.75}
  - {id: shelf_n2, room: office_n2, rect: [4.1, 9.2, 4.55, 11.2], height: 2.0}
  - {id: table_m, room: meeting, rect: [10.6, 9.9, 13.4, 11.1], height: 0.75}
  - {id: shelf_m, room: meeting, rect: [14.45, 9.5, 14.9, 12.5], height: 1.9}
  - {id: desk_w1a, room: office_w1, rect: [0.1, 3.1, 1.7, 3.85], height: 0.75}
  - {id: desk_w1b, room: office_w1, rect: [2.0, 3.1, 3.6, 3.85], height: 0.75}
  - {id: cabinet_w1, room: office_w1, rect: [5.0, 3.1, 6.4, 3.6], height: 1.9}
  - {id: desk_w2a, room: office_w2, rect: [0.1, 0.1, 1.7, 0.85], height: 0.75}
  - {id: desk_w2b, room: office_w2, rect: [2.0, 0.1, 3.6, 0.85], height: 0.75}
  - {id: shelf_w2, room: office_w2, rect: [0.1, 2.45, 2.1, 2.9], height: 2.0}
  - {id: bench_l1, room: lab, rect: [10.0, 1.2, 13.5, 2.0], height: 0.9}
  - {id: bench_l2, room: lab, rect: [10.0, 3.6, 13.5, 4.4], height: 0.9}
  - {id: shelf_l, room: lab, rect: [14.45, 0.5, 14.9, 3.5], height: 2.0}
  - {id: cabinet_l, room: lab, rect: [8.6, 5.4, 10.0, 5.9], height: 1.9}
evaluation_starts:  # 15 positions x 4 yaws = 60 episodes (start index = position * 4 + yaw)
  positions: [
    [2, 10.5],
    [3, 9],
    [1.5, 9],
    [6.5, 10.5],
    [8, 9],
    [5.25, 9],
    [8, 11.25],
    [12, 9],
    [13.5, 12],
    [3.25, 4.75],
    [5.5, 4.5],
    [3.25, 1.75],
    [5.5, 1],
    [11.75, 2.75],
    [14, 5],
  ]
  yaws_deg: [0, 90, 180, 270]
