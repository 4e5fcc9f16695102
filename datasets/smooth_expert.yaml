# Demonstrations for behaviour cloning from the smooth-turn expert (docs/smooth_expert.md): the
# thesis recipe's 30 flights on train_1..3 (same floors, counts and seeds as
# datasets/thesis_expert.yaml; the expert has no modes) plus 20 flights on 10 procedural training
# floors, gen:1000..gen:1009. Floors held out for evaluation and validation (test_A..C, gen:101,
# gen:201..212, gen:301..324) are never recorded.
#
#   uav-record --recipe=datasets/smooth_expert.yaml --repo-id=local/smooth_expert
#
# Episode i of an entry resets the env (and seeds the expert) with seed + i, so the set is
# reproducible, and --resume=true after an interruption records only the missing episodes.
description: >-
  50 smooth-turn expert trajectories: 30 on train_1..3 and 20 on gen:1000..gen:1009, ideal
  controller, random training spawns, 1500 s time limit.
entries:
  - {scene: train_1, expert: smooth, episodes: 8, seed: 1000}
  - {scene: train_1, expert: smooth, episodes: 2, seed: 1100}
  - {scene: train_2, expert: smooth, episodes: 8, seed: 2000}
  - {scene: train_2, expert: smooth, episodes: 2, seed: 2100}
  - {scene: train_3, expert: smooth, episodes: 9, seed: 3000}
  - {scene: train_3, expert: smooth, episodes: 1, seed: 3100}
  - {scene: "gen:1000", expert: smooth, episodes: 2, seed: 4000}
  - {scene: "gen:1001", expert: smooth, episodes: 2, seed: 4010}
  - {scene: "gen:1002", expert: smooth, episodes: 2, seed: 4020}
  - {scene: "gen:1003", expert: smooth, episodes: 2, seed: 4030}
  - {scene: "gen:1004", expert: smooth, episodes: 2, seed: 4040}
  - {scene: "gen:1005", expert: smooth, episodes: 2, seed: 4050}
  - {scene: "gen:1006", expert: smooth, episodes: 2, seed: 4060}
  - {scene: "gen:1007", expert: smooth, episodes: 2, seed: 4070}
  - {scene: "gen:1008", expert: smooth, episodes: 2, seed: 4080}
  - {scene: "gen:1009", expert: smooth, episodes: 2, seed: 4090}
