# Test floor B (unseen in training): an enfilade, rooms opening into each other around a long
# central gallery, a north corridor and a store room at the east end. All doors 0.9 m.
name: test_B
split: test
description: Enfilade of rooms around a 4 x 9 m gallery, a 14 x 2 m north corridor and a store, 0.9 m doors, 172 m2.
wall_thickness: 0.12
ceiling_height: 2.7
door_height: 2.1
rooms:
  - {id: office_1, kind: room, rect: [0, 0, 5, 4.5]}
  - {id: office_2, kind: room, rect: [0, 4.5, 5, 9]}
  - {id: gallery, kind: room, rect: [5, 0, 9, 9]}
  - {id: office_3, kind: room, rect: [9, 0, 14, 4.5]}
  - {id: office_4, kind: room, rect: [9, 4.5, 14, 9]}
  - {id: corridor, kind: corridor, rect: [0, 9, 14, 11]}
  - {id: store, kind: room, rect: [14, 5, 17, 11]}
doors:
  - {id: d_office_1_2, rooms: [office_1, office_2], center: [2.5, 4.5], width: 0.9}
  - {id: d_office_2, rooms: [office_2, corridor], center: [1.5, 9], width: 0.9}
  - {id: d_office_1_gallery, rooms: [office_1, gallery], center: [5, 2.0], width: 0.9}
  - {id: d_gallery, rooms: [gallery, corridor], center: [7, 9], width: 0.9}
  - {id: d_gallery_office_3, rooms: [gallery, office_3], center: [9, 2.0], width: 0.9}
  - {id: d_office_3_4, rooms: [office_3, office_4], center: [11.5, 4.5], width: 0.9}
  - {id: d_office_4, rooms: [office_4, corridor], center: [12.5, 9], width: 0.9}
  - {id: d_store, rooms: [store, corridor], center: [14, 10], width: 0.9}
furniture:
  - {id: desk_1a, room: office_1, rect: [0.1, 0.1, 1.7, 0.85], height: 0.75}
  - {id: desk_1b, room: office_1, rect: [0.1, 2.4, 0.85, 4.0], height: 0.75}
  - {id: shelf_1, room: office_1, rect: [2.6, 0.1, 4.6, 0.55], height: 1.9}
  - {id: desk_2a, room: office_2, rect: [3.2, 8.1, 4.8, 8.9], height: 0.75}
  - {id: desk_2b, room: office_2, rect: [4.15, 5.6, 4.9, 7.2], height: 0.75}
  - {id: shelf_2, room: office_2, rect: [0.1, 5.6, 0.55, 7.6], height: 2.0}
  - {id: table_g, room: gallery, rect: [6.4, 4.0, 7.6, 6.4], height: 0.75}
  - {id: cabinet_g1, room: gallery, rect: [8.45, 4.8, 8.9, 6.8], height: 1.9}
  - {id: cabinet_g2, room: gallery, rect: [5.1, 0.1, 6.5, 0.6], height: 1.9}
  - {id: desk_3a, room: office_3, rect: [12.2, 0.1, 13.8, 0.85], height: 0.75}
  - {id: desk_3b, room: office_3, rect: [13.1, 2.0, 13.9, 3.6], height: 0.75}
  - {id: shelf_3, room: office_3, rect: [9.6, 0.1, 11.6, 0.55], height: 2.0}
  - {id: desk_4a, room: office_4, rect: [9.1, 6.0, 9.9, 7.6], height: 0.75}
  - {id: desk_4b, room: office_4, rect: [13.1, 5.2, 13.9, 6.8], height: 0.75}
  - {id: cabinet_4, room: office_4, rect: [10.0, 8.45, 11.5, 8.9], height: 1.0}
  - {id: rack_s1, room: store, rect: [16.3, 5.1, 16.9, 8.6], height: 2.0}
  - {id: rack_s2, room: store, rect: [14.1, 5.1, 14.6, 8.0], height: 2.0}
evaluation_starts:  # 15 positions x 4 yaws = 60 episodes (start index = position * 4 + yaw)
  positions: [
    [2.5, 2.25],
    [4, 3.5],
    [4, 1.5],
    [2.5, 6.75],
    [1.25, 8],
    [7, 3.25],
    [8, 8],
    [8, 1],
    [11.5, 2.25],
    [10, 3.5],
    [10, 1.5],
    [11.5, 6.75],
    [13, 8],
    [15.5, 8],
    [15, 10],
  ]
  yaws_deg: [0, 90, 180, 270]
