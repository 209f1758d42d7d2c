# TQC (sb3-contrib) hyperparameters in rl-baselines3-zoo's format, read by `redundant-avoid train --algo tqc`
# (agents/training/train.py; agents/training/sb3.py:resolve_hyperparams) and by the zoo itself:
#   python -m rl_zoo3.train --algo tqc --env RedundantAvoid-v0 --gym-packages redundant_avoid_env \
#       --conf-file agents/hyperparams/tqc.yml --env-kwargs action_mode:"'end_effector_null_space'" \
#       collision_penalty:10.0 proximity_penalty:1.0 terminate_on_collision:True
#
# TQC (Kuznetsov et al., ICML 2020) is SAC with distributional critics whose top quantiles are dropped from the
# target, which controls the critics' overestimation; it is the zoo's choice for the robotics reaching tasks. These
# entries are sac.yml's recipe unchanged (16 sub-envs, 2 gradient steps per vector step, batch 256, learning rate
# 7e-4, gamma 0.98, tau 0.02, 256x256 MLP, the training-only avoidance reward), with TQC's default critics
# (2 nets of 25 quantiles, 2 dropped per net), so that a difference from the SAC runs is the algorithm's.
RedundantAvoid-v0: &end_effector
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  learning_rate: !!float 7e-4
  buffer_size: 1000000
  batch_size: 256
  gamma: 0.98
  tau: 0.02
  train_freq: 1
  gradient_steps: 2
  learning_starts: 5000
  top_quantiles_to_drop_per_net: 2
  policy_kwargs: "dict(net_arch=[256, 256], n_critics=2, n_quantiles=25)"

# This project's entry for --action-mode end_effector: the zoo entry with the training-only reward arguments.
RedundantAvoid-v0-end_effector:
  <<: *end_effector
  env_kwargs:
    collision_penalty: 10.0
    proximity_penalty: 1.0
    terminate_on_collision: true

# This project's entry for --action-mode end_effector_null_space (the end-effector velocity plus a null-space joint
# velocity, redundant_avoid_env/end_effector.py): the same recipe. models/level0_ee_ns_tqc trained with it as it is
# (stopped at 0.75 M steps). models/level0_ee_ns_tqc_p30 trained with it and the collision penalty 30 instead of 10
# (`--hp env_kwargs.collision_penalty=30`), to 0.875 M steps: the entry RedundantAvoidPenalized-v0 below is that
# recipe by id (models/README.md has the commands).
RedundantAvoid-v0-end_effector_null_space:
  <<: *end_effector
  env_kwargs:
    collision_penalty: 10.0
    proximity_penalty: 1.0
    terminate_on_collision: true

# RedundantAvoidPenalized-v0: level 0 under the direct learners' training reward, registered as an id
# (redundant_avoid_env/levels/penalized.py: collision_penalty 30, proximity_penalty 1, terminate_on_collision).
# The recipe of models/level0_ee_ns_tqc_p30 by id, with no env_kwargs (the zoo's entries take none; the reward
# comes with the id):
#   python -m rl_zoo3.train --algo tqc --env RedundantAvoidPenalized-v0 --gym-packages redundant_avoid_env \
#       --conf-file agents/hyperparams/tqc.yml --env-kwargs action_mode:"'end_effector_null_space'"
#   redundant-avoid train --algo tqc --hyperparams-key RedundantAvoidPenalized-v0 --action-mode end_effector_null_space
# (this project's loader adds the variant's reward arguments, so both train on the same env).
RedundantAvoidPenalized-v0:
  <<: *end_effector
  n_timesteps: 875000
