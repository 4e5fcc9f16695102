# Training floor 1: a straight corridor with offices on both sides (double-loaded corridor).
name: train_1
split: train
description: Double-loaded corridor (14 x 2.4 m), five offices and a meeting room, 187.6 m2.
wall_thickness: 0.12
ceiling_height: 2.7
door_height: 2.1
rooms:
  - {id: corridor, kind: corridor, rect: [0, 5, 14, 7.4]}
  - {id: office_1, kind: room, rect: [0, 0, 4, 5]}
  - {id: office_2, kind: room, rect: [4, 0, 9, 5]}
  - {id: office_3, kind: room, rect: [9, 0, 14, 5]}
  - {id: meeting, kind: room, rect: [0, 7.4, 6, 13.4]}
  - {id: office_4, kind: room, rect: [6, 7.4, 10, 13.4]}
  - {id: office_5, kind: room, rect: [10, 7.4, 14, 13.4]}
doors:
  - {id: d_office_1, rooms: [office_1, corridor], center: [2.8, 5], width: 1.0}
  - {id: d_office_2, rooms: [office_2, corridor], center: [6.5, 5], width: 1.2}
  - {id: d_office_3, rooms: [office_3, corridor], center: [10.2, 5], width: 1.0}
  - {id: d_office_2_3, rooms: [office_2, office_3], center: [9, 2.5], width: 1.0}
  - {id: d_meeting, rooms: [meeting, corridor], center: [3, 7.4], width: 1.8}
  - {id: d_office_4, rooms: [office_4, corridor], center: [7, 7.4], width: 1.0}
  - {id: d_office_5, rooms: [office_5, corridor], center: [12.8, 7.4], width: 1.1}
furniture:
  # office_1: two desks on the window wall and a bookshelf
  - {id: desk_1a, room: office_1, rect: [0.1, 0.1, 1.7, 0.85], height: 0.75}
  - {id: desk_1b, room: office_1, rect: [2.2, 0.1, 3.8, 0.85], height: 0.75}
  - {id: shelf_1, room: office_1, rect: [3.45, 1.5, 3.9, 3.5], height: 1.9}
  # office_2: two desks, a tall shelf and a structural pillar
  - {id: desk_2a, room: office_2, rect: [4.1, 0.1, 5.7, 0.85], height: 0.75}
  - {id: desk_2b, room: office_2, rect: [5.9, 0.1, 7.5, 0.85], height: 0.75}
  - {id: shelf_2, room: office_2, rect: [4.1, 2.0, 4.55, 4.0], height: 2.0}
  - {id: pillar_2, room: office_2, rect: [6.9, 3.0, 7.3, 3.4], height: 2.7, class: wall}
  # office_3
  - {id: desk_3a, room: office_3, rect: [12.25, 0.1, 13.85, 0.85], height: 0.75}
  - {id: desk_3b, room: office_3, rect: [13.1, 1.5, 13.85, 3.1], height: 0.75}
  - {id: shelf_3, room: office_3, rect: [11.0, 4.45, 13.0, 4.9], height: 1.9}
  # meeting room: a table, a sideboard and a shelf
  - {id: table_m, room: meeting, rect: [1.8, 9.6, 4.2, 10.8], height: 0.75}
  - {id: sideboard_m, room: meeting, rect: [0.1, 12.8, 1.7, 13.3], height: 0.9}
  - {id: shelf_m, room: meeting, rect: [5.45, 9.0, 5.9, 11.0], height: 1.9}
  # office_4
  - {id: desk_4a, room: office_4, rect: [6.1, 12.5, 7.7, 13.3], height: 0.75}
  - {id: desk_4b, room: office_4, rect: [8.2, 12.5, 9.8, 13.3], height: 0.75}
  - {id: shelf_4, room: office_4, rect: [9.45, 8.6, 9.9, 10.6], height: 2.0}
  # office_5
  - {id: desk_5a, room: office_5, rect: [13.1, 10.0, 13.9, 11.6], height: 0.75}
  - {id: desk_5b, room: office_5, rect: [10.1, 12.5, 11.7, 13.3], height: 0.75}
  - {id: cabinet_5, room: office_5, rect: [10.1, 8.0, 10.6, 9.2], height: 1.1}
evaluation_starts:  # 15 positions x 4 yaws = 60 episodes (start index = position * 4 + yaw)
  positions: [
    [2, 2.5],
    [1, 4],
    [6.5, 2.25],
    [8, 4],
    [11.5, 2.5],
    [10, 1],
    [10, 4],
    [3, 11.65],
    [1, 8.4],
    [5, 8.4],
    [8, 10.4],
    [7.25, 8.4],
    [7, 11.65],
    [12, 10.4],
    [13, 8.4],
  ]
  yaws_deg: [0, 90, 180, 270]
