"""Training: the recipe (:mod:`~sb3_mavsn.training.train`, configured by a
:class:`~sb3_mavsn.training.config.TrainConfig`), the imitation warm start from the privileged
teacher, crash-safe checkpoints and shipping a trained policy with its model card."""
