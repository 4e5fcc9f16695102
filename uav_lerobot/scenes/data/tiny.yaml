# A tiny two-room floor for tests and quick demos: an office and a meeting room joined by a
# 1.2 m doorway. Not part of the thesis catalog (split: dev).
name: tiny
split: dev
description: Two rooms (5 x 4 m and 4 x 4 m) joined by one doorway, a desk and a shelf.
wall_thickness: 0.12
ceiling_height: 2.6
rooms:
  - {id: office, kind: room, rect: [0, 0, 5, 4]}
  - {id: meeting, kind: room, rect: [5, 0, 9, 4]}
doors:
  - {id: d_office_meeting, rooms: [office, meeting], center: [5, 2], width: 1.2}
furniture:
  - {id: desk, room: office, rect: [0.4, 0.4, 2.0, 1.2], height: 0.75}
  - {id: shelf, room: meeting, rect: [8.4, 2.5, 8.9, 3.8], height: 2.0}
evaluation_starts:
  positions: [[2.5, 2.5], [7, 1.5]]
  yaws_deg: [0, 90, 180, 270]
