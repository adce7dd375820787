description: >-
  The sdp config with one change in its data: the skill excursions last 2 s each way
  (configs/data/excursions_2s.yaml) in place of one chunk, so that a chunk starting in an
  excursion's first second is its skill alone; the same episodes, points and skills otherwise.
  The recipe's sdp forced to a skill moves as it in 46 of 216 forks (eval --steer 3).
base: sdp.yaml
data:
  recipe: [configs/data/sdp.yaml, configs/data/random.yaml, configs/data/excursions_2s.yaml, configs/data/chains.yaml]
