# The thesis's expert data set: 30 frontier-expert trajectories over the three training floors,
# 25 in the standard mode and 5 in the challenging mode, each from a random training spawn.
#
#   uav-record --recipe=datasets/thesis_expert.yaml --repo-id=local/thesis_expert
#
# Seeds are fixed: episode i of an entry resets the env (and seeds the expert) with seed + i,
# so the set is reproducible, and rerunning the command with --resume=true after an
# interruption records only the missing episodes. Keys per entry: scene, expert, episodes,
# and optionally mode (standard | challenging), seed, controller, spawn, time_limit_s.
description: >-
  Thesis expert data set: 30 frontier trajectories on train_1..3 (25 standard, 5 challenging),
  ideal controller, random training spawns, 1500 s time limit.
entries:
  - {scene: train_1, expert: frontier, mode: standard,    episodes: 8, seed: 1000}
  - {scene: train_1, expert: frontier, mode: challenging, episodes: 2, seed: 1100}
  - {scene: train_2, expert: frontier, mode: standard,    episodes: 8, seed: 2000}
  - {scene: train_2, expert: frontier, mode: challenging, episodes: 2, seed: 2100}
  - {scene: train_3, expert: frontier, mode: standard,    episodes: 9, seed: 3000}
  - {scene: train_3, expert: frontier, mode: challenging, episodes: 1, seed: 3100}
