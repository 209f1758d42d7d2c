# SAC (Stable-Baselines3) hyperparameters in rl-baselines3-zoo's format, read by `redundant-avoid train --algo sac`
# (agents/training/train.py; agents/training/sb3.py:resolve_hyperparams) and by the zoo itself. An entry named by an
# env id is the zoo's and holds no env_kwargs (the zoo takes env arguments from --env-kwargs):
#   python -m rl_zoo3.train --algo sac --env RedundantAvoid-v0 --gym-packages redundant_avoid_env \
#       --conf-file agents/hyperparams/sac.yml --env-kwargs action_mode:"'end_effector'" collision_penalty:10.0 \
#       proximity_penalty:1.0 terminate_on_collision:True
#
# The direct level-0 recipe (nothing analytic in the loop, models/level0_ee_sac): the agent commands the
# end-effector velocity (action_mode end_effector) and learns to avoid the obstacle from the reward alone.
# Training-only reward arguments make collisions expensive (collision_penalty 10, proximity_penalty 1,
# terminate_on_collision); the success criterion, the tolerance and the registered env are unchanged. Off-policy,
# so the rare collisions stay in the replay buffer; 16 sub-envs and 2 gradient steps per vector step (one update
# per 8 transitions) keep it near PPO's wall time on 2 CPU cores. Deployed sampled (SAC's squashed Gaussian):
# its mean action stalls short of the 0.1 goal tolerance.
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
  policy_kwargs: "dict(net_arch=[256, 256])"

# This project's entry for --action-mode end_effector: the zoo entry with the training-only reward arguments.
RedundantAvoid-v0-end_effector:
  <<: *end_effector
  env_kwargs:
    collision_penalty: 10.0
    proximity_penalty: 1.0
    terminate_on_collision: true

# This project's entry for --action-mode end_effector_null_space: the same recipe with posture control, the
# end-effector velocity plus a null-space joint velocity (redundant_avoid_env/end_effector.py), so that the agent
# can also keep the inner links off the obstacle.
# models/level0_ee_ns_sac trained with this entry as it is; models/level0_ee_ns_sac_margin adds
# --hp env_kwargs.proximity_margin=0.5 (zoo: --env-kwargs proximity_margin:0.5), the near-miss cost from 0.5.
RedundantAvoid-v0-end_effector_null_space:
  <<: *end_effector
  env_kwargs:
    collision_penalty: 10.0
    proximity_penalty: 1.0
    terminate_on_collision: true

# RedundantAvoidPenalized-v0: level 0 under the direct learners' training reward, registered as an id
# (redundant_avoid_env/levels/penalized.py: collision_penalty 30, proximity_penalty 1, terminate_on_collision).
# tqc.yml's recipe of models/level0_ee_ns_tqc_p30 with SAC (the same entry there), by id, with no env_kwargs (the zoo's entries take none; the reward
# comes with the id):
#   python -m rl_zoo3.train --algo sac --env RedundantAvoidPenalized-v0 --gym-packages redundant_avoid_env \
#       --conf-file agents/hyperparams/sac.yml --env-kwargs action_mode:"'end_effector_null_space'"
#   redundant-avoid train --algo sac --hyperparams-key RedundantAvoidPenalized-v0 --action-mode end_effector_null_space
# (this project's loader adds the variant's reward arguments, so both train on the same env).
RedundantAvoidPenalized-v0:
  <<: *end_effector
  n_timesteps: 875000
