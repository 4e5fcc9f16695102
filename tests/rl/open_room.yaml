# A single open 5 x 5 m room without furniture: the SAC learning test's scene. Spinning in
# place from near the centre sees (almost) all of it; flying straight hits a wall within ~10
# steps, so a policy has to learn to turn and keep clear of the walls to reach 80 % coverage.
name: open_room
split: dev
description: One empty 5 x 5 m room.
wall_thickness: 0.12
ceiling_height: 2.6
rooms:
  - {id: room, kind: room, rect: [0, 0, 5, 5]}
doors: []
furniture: []
evaluation_starts:
  positions: [[2.5, 2.5], [1.5, 1.5]]
  yaws_deg: [0, 90, 180, 270]
