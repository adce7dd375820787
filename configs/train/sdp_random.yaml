description: >-
  Candidate for the shipped sdp: the sdp config on its data plus the randomised scenes of
  configs/data/random.yaml and the skill excursions of configs/data/excursions.yaml, trained
  longer for the larger set. Not yet trained and evaluated.
base: sdp.yaml
data:
  recipe: [configs/data/sdp.yaml, configs/data/random.yaml, configs/data/excursions.yaml]
steps: 20000
