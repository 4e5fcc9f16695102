# Test floor C (unseen in training): a 12 x 10 m open-plan office with desk clusters, tall
# cabinets and a pillar, two meeting rooms, and a north corridor to a kitchen and two offices.
# All doors 0.9 m.
name: test_C
split: test
description: Open-plan office (12 x 10 m), two meeting rooms, a 16 x 2 m corridor, a kitchen and two offices, 0.9 m doors, 256 m2.
wall_thickness: 0.12
ceiling_height: 3.0
door_height: 2.1
rooms:
  - {id: open_office, kind: open, rect: [0, 0, 12, 10]}
  - {id: meeting_1, kind: room, rect: [12, 0, 16, 5]}
  - {id: meeting_2, kind: room, rect: [12, 5, 16, 10]}
  - {id: corridor, kind: corridor, rect: [0, 10, 16, 12]}
  - {id: kitchen, kind: room, rect: [0, 12, 5, 16]}
  - {id: office_1, kind: room, rect: [5, 12, 10, 16]}
  - {id: office_2, kind: room, rect: [10, 12, 16, 16]}
doors:
  - {id: d_meeting_1, rooms: [open_office, meeting_1], center: [12, 2.5], width: 0.9}
  - {id: d_meeting_2, rooms: [open_office, meeting_2], center: [12, 7.5], width: 0.9}
  - {id: d_open_west, rooms: [open_office, corridor], center: [3, 10], width: 0.9}
  - {id: d_open_east, rooms: [open_office, corridor], center: [9, 10], width: 0.9}
  - {id: d_kitchen, rooms: [kitchen, corridor], center: [2.5, 12], width: 0.9}
  - {id: d_office_1, rooms: [office_1, corridor], center: [7.5, 12], width: 0.9}
  - {id: d_office_2, rooms: [office_2, corridor], center: [13, 12], width: 0.9}
furniture:
  # four clusters of four desks
  - {id: desk_a1, room: open_office, rect: [1.5, 1.5, 3.1, 2.3], height: 0.75}
  - {id: desk_a2, room: open_office, rect: [3.1, 1.5, 4.7, 2.3], height: 0.75}
  - {id: desk_a3, room: open_office, rect: [1.5, 2.3, 3.1, 3.1], height: 0.75}
  - {id: desk_a4, room: open_office, rect: [3.1, 2.3, 4.7, 3.1], height: 0.75}
  - {id: desk_b1, room: open_office, rect: [6.5, 1.5, 8.1, 2.3], height: 0.75}
  - {id: desk_b2, room: open_office, rect: [8.1, 1.5, 9.7, 2.3], height: 0.75}
  - {id: desk_b3, room: open_office, rect: [6.5, 2.3, 8.1, 3.1], height: 0.75}
  - {id: desk_b4, room: open_office, rect: [8.1, 2.3, 9.7, 3.1], height: 0.75}
  - {id: desk_c1, room: open_office, rect: [1.5, 5.5, 3.1, 6.3], height: 0.75}
  - {id: desk_c2, room: open_office, rect: [3.1, 5.5, 4.7, 6.3], height: 0.75}
  - {id: desk_c3, room: open_office, rect: [1.5, 6.3, 3.1, 7.1], height: 0.75}
  - {id: desk_c4, room: open_office, rect: [3.1, 6.3, 4.7, 7.1], height: 0.75}
  - {id: desk_d1, room: open_office, rect: [6.5, 5.5, 8.1, 6.3], height: 0.75}
  - {id: desk_d2, room: open_office, rect: [8.1, 5.5, 9.7, 6.3], height: 0.75}
  - {id: desk_d3, room: open_office, rect: [6.5, 6.3, 8.1, 7.1], height: 0.75}
  - {id: desk_d4, room: open_office, rect: [8.1, 6.3, 9.7, 7.1], height: 0.75}
  - {id: cabinet_o1, room: open_office, rect: [11.45, 4.2, 11.9, 5.8], height: 1.9}
  - {id: cabinet_o2, room: open_office, rect: [0.1, 3.5, 0.55, 5.0], height: 1.9}
  - {id: cabinet_o3, room: open_office, rect: [5.0, 0.1, 6.8, 0.55], height: 1.9}
  - {id: pillar_o, room: open_office, rect: [5.4, 4.1, 5.8, 4.5], height: 3.0, class: wall}
  - {id: printer_o, room: open_office, rect: [10.0, 8.9, 11.2, 9.5], height: 1.2}
  - {id: cabinet_o4, room: open_office, rect: [9.0, 0.1, 10.8, 0.55], height: 1.9}
  - {id: sofa_o, room: open_office, rect: [0.1, 8.3, 2.1, 9.1], height: 0.8}
  - {id: table_m1, room: meeting_1, rect: [14.6, 1.4, 15.8, 3.6], height: 0.75}
  - {id: shelf_m1, room: meeting_1, rect: [12.2, 0.1, 13.7, 0.55], height: 1.9}
  - {id: table_m2, room: meeting_2, rect: [14.6, 6.4, 15.8, 8.6], height: 0.75}
  - {id: counter_k, room: kitchen, rect: [0.1, 15.3, 3.1, 15.9], height: 0.9}
  - {id: fridge_k, room: kitchen, rect: [4.2, 15.2, 4.9, 15.9], height: 1.9}
  - {id: table_k, room: kitchen, rect: [1.5, 13.4, 2.7, 14.2], height: 0.75}
  - {id: desk_1a, room: office_1, rect: [5.1, 15.1, 6.7, 15.9], height: 0.75}
  - {id: desk_1b, room: office_1, rect: [8.3, 15.1, 9.9, 15.9], height: 0.75}
  - {id: shelf_1, room: office_1, rect: [9.45, 12.9, 9.9, 14.5], height: 2.0}
  - {id: desk_2a, room: office_2, rect: [10.1, 15.1, 11.7, 15.9], height: 0.75}
  - {id: desk_2b, room: office_2, rect: [15.1, 13.5, 15.9, 15.1], height: 0.75}
  - {id: shelf_2, room: office_2, rect: [10.1, 12.9, 10.55, 14.6], height: 2.0}
evaluation_starts:  # 15 positions x 4 yaws = 60 episodes (start index = position * 4 + yaw)
  positions: [
    [5.75, 5.25],
    [11, 1.25],
    [11, 8],
    [3, 9],
    [1.5, 4],
    [7, 9],
    [13.75, 2.5],
    [13, 4],
    [13.75, 7.5],
    [13, 6],
    [3.5, 14],
    [7.5, 14],
    [6, 13],
    [13, 14],
    [11.5, 13],
  ]
  yaws_deg: [0, 90, 180, 270]
