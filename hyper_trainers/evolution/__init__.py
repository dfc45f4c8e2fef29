"""The evolution run kind: a typed config (:mod:`.config`) prepared into its parts, one way down
(:mod:`.prepare`), opened, resumed and trained (:mod:`.kind`), and its controllers replayed
(:mod:`.replay`) and drawn (:mod:`.show`). It sits beside :mod:`hyper_trainers.baselines` (the
PPO run kind) above :mod:`hyper_trainers.runs`, what every run kind shares; neither imports the
other, and :mod:`hyper_trainers.training` knows both."""
