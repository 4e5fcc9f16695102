# Training floor 3: rooms in a ring around a central core (lifts and stairs, not flyable),
# a west hallway, and doors between neighbouring rooms, so the floor has loops.
name: train_3
split: train
description: Ring of six rooms around a 4 x 4 m core, with a west hallway (12 x 2.5 m), 182 m2.
wall_thickness: 0.12
ceiling_height: 2.6
door_height: 2.1
rooms:
  - {id: hall, kind: corridor, rect: [-2.5, 0, 0, 12]}
  - {id: office_1, kind: room, rect: [0, 0, 5, 4]}
  - {id: office_2, kind: room, rect: [0, 4, 5, 8]}
  - {id: workroom, kind: room, rect: [5, 0, 14, 4]}
  - {id: office_3, kind: room, rect: [9, 4, 14, 8]}
  - {id: office_4, kind: room, rect: [9, 8, 14, 12]}
  - {id: meeting, kind: room, rect: [0, 8, 9, 12]}
doors:
  - {id: d_office_1, rooms: [hall, office_1], center: [0, 2], width: 1.0}
  - {id: d_office_2, rooms: [hall, office_2], center: [0, 6], width: 1.0}
  - {id: d_meeting, rooms: [hall, meeting], center: [0, 10], width: 1.6}
  - {id: d_office_1_workroom, rooms: [office_1, workroom], center: [5, 2], width: 1.0}
  - {id: d_office_1_2, rooms: [office_1, office_2], center: [2.5, 4], width: 1.0}
  - {id: d_workroom_office_3, rooms: [workroom, office_3], center: [11.5, 4], width: 1.2}
  - {id: d_office_3_4, rooms: [office_3, office_4], center: [11.5, 8], width: 1.0}
  - {id: d_office_4_meeting, rooms: [office_4, meeting], center: [9, 10], width: 1.2}
walls:
  - {id: screen_w, from: [10, 0], to: [10, 1.5]}
furniture:
  - {id: desk_1a, room: office_1, rect: [0.6, 0.1, 2.2, 0.85], height: 0.75}
  - {id: desk_1b, room: office_1, rect: [2.8, 0.1, 4.4, 0.85], height: 0.75}
  - {id: shelf_1, room: office_1, rect: [3.4, 3.45, 4.9, 3.9], height: 1.9}
  - {id: desk_2a, room: office_2, rect: [4.1, 4.6, 4.9, 6.2], height: 0.75}
  - {id: desk_2b, room: office_2, rect: [1.0, 7.1, 2.6, 7.9], height: 0.75}
  - {id: shelf_2, room: office_2, rect: [3.0, 7.45, 4.9, 7.9], height: 2.0}
  - {id: desk_w1, room: workroom, rect: [6.5, 1.2, 8.1, 2.0], height: 0.75}
  - {id: desk_w2, room: workroom, rect: [8.1, 1.2, 9.7, 2.0], height: 0.75}
  - {id: desk_w3, room: workroom, rect: [6.5, 2.0, 8.1, 2.8], height: 0.75}
  - {id: desk_w4, room: workroom, rect: [8.1, 2.0, 9.7, 2.8], height: 0.75}
  - {id: shelf_w, room: workroom, rect: [13.45, 0.5, 13.9, 2.5], height: 1.9}
  - {id: cabinet_w, room: workroom, rect: [10.5, 0.1, 12.5, 0.6], height: 1.0}
  - {id: desk_3a, room: office_3, rect: [13.1, 4.8, 13.9, 6.4], height: 0.75}
  - {id: desk_3b, room: office_3, rect: [9.1, 5.5, 9.9, 7.1], height: 0.75}
  - {id: shelf_3, room: office_3, rect: [9.1, 4.1, 10.5, 4.55], height: 1.9}
  - {id: desk_4a, room: office_4, rect: [11.6, 11.1, 13.2, 11.9], height: 0.75}
  - {id: desk_4b, room: office_4, rect: [13.1, 8.6, 13.9, 10.2], height: 0.75}
  - {id: shelf_4, room: office_4, rect: [9.1, 11.45, 11.0, 11.9], height: 2.0}
  - {id: table_m, room: meeting, rect: [2.5, 9.4, 6.5, 10.6], height: 0.75}
  - {id: cabinet_m, room: meeting, rect: [1.0, 11.45, 3.0, 11.9], height: 1.0}
  - {id: shelf_m, room: meeting, rect: [6.0, 11.45, 8.0, 11.9], height: 2.0}
evaluation_starts:  # 15 positions x 4 yaws = 60 episodes (start index = position * 4 + yaw)
  positions: [
    [2.5, 2],
    [1, 3],
    [4, 2.5],
    [2.5, 6],
    [1, 5],
    [1.25, 6.25],
    [10.5, 2.25],
    [12.75, 3],
    [11.5, 6],
    [12.5, 7],
    [11.5, 10],
    [10, 9],
    [10, 10.5],
    [1.75, 10],
    [7.25, 9.75],
  ]
  yaws_deg: [0, 90, 180, 270]
