# The thesis's 30 trajectories flown by the memoryless window-frontier pilot instead of the
# frontier expert: the same floors, episode counts and seeds as datasets/thesis_expert.yaml
# (the challenging-mode entries become standard ones: the pilot has no modes).
#
#   uav-record --recipe=datasets/thesis_window.yaml --repo-id=local/thesis_window
#
# Each label is a function of the map inside the crop's disk, the pose and the depth line, so a
# policy of the O4 observation can copy it (uav_lerobot/experts/window.py, docs/dagger.md).
description: >-
  30 window-frontier trajectories on train_1..3, ideal controller, random training spawns,
  1500 s time limit.
entries:
  - {scene: train_1, expert: window_frontier, episodes: 8, seed: 1000}
  - {scene: train_1, expert: window_frontier, episodes: 2, seed: 1100}
  - {scene: train_2, expert: window_frontier, episodes: 8, seed: 2000}
  - {scene: train_2, expert: window_frontier, episodes: 2, seed: 2100}
  - {scene: train_3, expert: window_frontier, episodes: 9, seed: 3000}
  - {scene: train_3, expert: window_frontier, episodes: 1, seed: 3100}
