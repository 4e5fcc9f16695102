# Training floor 2: an L-shaped corridor (south and east legs) with rooms inside the L,
# a lab east of it and a kitchen south of it.
name: train_2
split: train
description: L-shaped corridor (12 x 2.5 m and 10 x 2.5 m), four offices, a lab and a kitchen, 225 m2.
wall_thickness: 0.12
ceiling_height: 2.8
door_height: 2.1
rooms:
  - {id: hall_south, kind: corridor, rect: [0, 0, 12, 2.5]}
  - {id: hall_east, kind: corridor, rect: [9.5, 2.5, 12, 12.5]}
  - {id: office_1, kind: room, rect: [0, 2.5, 4.5, 8.5]}
  - {id: office_2, kind: room, rect: [4.5, 2.5, 9.5, 8.5]}
  - {id: office_3, kind: room, rect: [0, 8.5, 4.5, 12.5]}
  - {id: meeting, kind: room, rect: [4.5, 8.5, 9.5, 12.5]}
  - {id: lab, kind: room, rect: [12, 5, 18, 12.5]}
  - {id: kitchen, kind: room, rect: [3, -5, 9, 0]}
doors:
  - {id: d_halls, rooms: [hall_south, hall_east], center: [10.75, 2.5], width: 2.0}
  - {id: d_office_1, rooms: [office_1, hall_south], center: [2.2, 2.5], width: 1.2}
  - {id: d_office_2, rooms: [office_2, hall_east], center: [9.5, 5.5], width: 1.0}
  - {id: d_office_1_3, rooms: [office_1, office_3], center: [2.2, 8.5], width: 1.0}
  - {id: d_meeting, rooms: [meeting, hall_east], center: [9.5, 10.5], width: 1.6}
  - {id: d_office_3_meeting, rooms: [office_3, meeting], center: [4.5, 10.5], width: 1.0}
  - {id: d_lab, rooms: [lab, hall_east], center: [12, 9], width: 2.0}
  - {id: d_kitchen, rooms: [kitchen, hall_south], center: [6, 0], width: 1.4}
furniture:
  - {id: desk_1a, room: office_1, rect: [0.1, 4.0, 0.9, 5.6], height: 0.75}
  - {id: desk_1b, room: office_1, rect: [0.1, 6.0, 0.9, 7.6], height: 0.75}
  - {id: shelf_1, room: office_1, rect: [3.95, 3.0, 4.4, 5.0], height: 1.9}
  - {id: desk_2a, room: office_2, rect: [5.8, 4.6, 7.4, 5.4], height: 0.75}
  - {id: desk_2b, room: office_2, rect: [5.8, 5.4, 7.4, 6.2], height: 0.75}
  - {id: shelf_2, room: office_2, rect: [4.6, 2.6, 6.6, 3.05], height: 2.0}
  - {id: cabinet_2, room: office_2, rect: [8.9, 7.2, 9.4, 8.4], height: 1.1}
  - {id: desk_3a, room: office_3, rect: [0.1, 11.6, 1.7, 12.4], height: 0.75}
  - {id: desk_3b, room: office_3, rect: [2.4, 11.6, 4.0, 12.4], height: 0.75}
  - {id: shelf_3, room: office_3, rect: [0.1, 9.0, 0.55, 10.8], height: 1.9}
  - {id: table_m, room: meeting, rect: [6.0, 9.9, 8.0, 11.1], height: 0.75}
  - {id: sideboard_m, room: meeting, rect: [5.5, 12.0, 7.5, 12.4], height: 0.9}
  - {id: bench_l1, room: lab, rect: [13.5, 6.5, 16.5, 7.3], height: 0.9}
  - {id: bench_l2, room: lab, rect: [13.5, 9.5, 16.5, 10.3], height: 0.9}
  - {id: shelf_l1, room: lab, rect: [17.45, 5.5, 17.9, 8.0], height: 2.0}
  - {id: shelf_l2, room: lab, rect: [17.45, 9.5, 17.9, 12.0], height: 2.0}
  - {id: counter_k, room: kitchen, rect: [3.1, -4.9, 6.1, -4.3], height: 0.9}
  - {id: fridge_k, room: kitchen, rect: [6.5, -4.9, 7.2, -4.2], height: 1.9}
  - {id: table_k, room: kitchen, rect: [6.8, -2.8, 8.0, -1.6], height: 0.75}
evaluation_starts:  # 15 positions x 4 yaws = 60 episodes (start index = position * 4 + yaw)
  positions: [
    [2.25, 5.5],
    [3.5, 7.5],
    [1.5, 3.5],
    [1.75, 7.25],
    [8.25, 5.5],
    [6.25, 7.5],
    [7.25, 3.5],
    [2.25, 10.5],
    [3.5, 9.5],
    [15, 8.75],
    [13, 11.5],
    [16.5, 11.5],
    [6, -2.5],
    [8, -4],
    [4, -1],
  ]
  yaws_deg: [0, 90, 180, 270]
