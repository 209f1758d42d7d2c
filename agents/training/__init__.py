"""Training: a PPO, SAC or TQC run (:mod:`.train`) over SB3 pieces (:mod:`.sb3`: hyperparameters, envs, learning
curves), imitation and demonstrations, callbacks and RLlib. Uses ``agents.evaluation`` and ``agents.policies``;
imports nothing of ``agents.cli``."""
