# PPO hyperparameters for the RedundantAvoid levels, loadable by rl-baselines3-zoo as it is and read by this
# project's agents/training.py:load_hyperparams (scripts/train_ppo.py).
#
# Keys:
#   RedundantAvoid-v0, RedundantAvoidLevel1-v0, RedundantAvoidLevel2-v0
#       one zoo entry per registered env id, only the zoo's own key names: the zoo picks the entry of its --env.
#       They hold the direct (joint_velocity, the registered env's action mode) settings, so the zoo trains each
#       level exactly as registered:
#         python -m rl_zoo3.train --algo ppo --env RedundantAvoidLevel1-v0 --gym-packages redundant_avoid_env \
#             --conf-file agents/hyperparams/ppo.yml
#       This project's load_hyperparams(action_mode="joint_velocity") falls back to "RedundantAvoid-v0".
#   RedundantAvoid-v0-residual
#       this project's residual entry (the zoo never reads it: it is not an env id): load_hyperparams picks
#       "RedundantAvoid-v0-<action_mode>" first. Its env_kwargs key is this project's (the zoo takes env arguments
#       from --env-kwargs on its command line instead). The zoo trains the residual policy with this entry's
#       values given on the command line (README, "Training any level with rl-baselines3-zoo").
#
# Values follow the zoo's conventions:
#   n_envs, n_timesteps, policy         - zoo keys (n_timesteps may be a float such as 1.0e6)
#   learning_rate / clip_range          - a number or "lin_<initial>" (linear decay to 0 over the run)
#   normalize                           - false, true (VecNormalize defaults, i.e. also norm_reward, gamma from
#                                         here, as in the zoo) or a string dict of VecNormalize kwargs
#   policy_kwargs                       - a string evaluated with dict/nn/th in scope, as in the zoo
#   any other key                       - a PPO() keyword argument (gamma, gae_lambda, n_epochs, ...)
# Override any of them with `--hp KEY=VALUE` (value parsed as YAML; `--hp env_kwargs.n_obstacles=3` for nested).
#
# Initialization of the residual policy: SB3's ActorCriticPolicy initializes the action net orthogonally with
# gain 0.01 (ortho_init=True, policies.py "module_gains"), so the deterministic action at step 0 is ~0 and the
# residual agent starts as the analytic controller (checked with SB3 2.9.2: |mean action| 0.004 on average and
# 0.02 at most over 2000 random in-bounds observations).
# log_std_init=-2 gives an exploration std of exp(-2)=0.135 on the action, i.e. 0.068 of the normalized
# joint-speed command after residual_scale=0.5.

RedundantAvoid-v0: &direct
  n_envs: 16
  n_timesteps: !!float 5e6
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 1024
  gamma: 0.99
  gae_lambda: 0.95
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: lin_3e-4
  clip_range: 0.2
  max_grad_norm: 0.5
  vf_coef: 0.5
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  # From scratch the agent must learn the reaching itself: a wider net and a larger initial std (exp(-0.5)=0.61).
  policy_kwargs: "dict(log_std_init=-0.5, ortho_init=True, net_arch=dict(pi=[256, 256], vf=[256, 256]))"

# The levels: the same settings (a YAML anchor; the zoo's and this project's loaders both resolve it).
RedundantAvoidLevel1-v0:
  <<: *direct

RedundantAvoidLevel2-v0:
  <<: *direct

RedundantAvoidLevel3-v0:
  <<: *direct

RedundantAvoid-v0-residual:
  n_envs: 16
  n_timesteps: !!float 2e6
  policy: 'MlpPolicy'
  n_steps: 256            # 16 x 256 = 4096 steps per update; episodes last ~20-30 steps under the controller
  batch_size: 1024        # 4 minibatches x 10 epochs = 40 gradient steps per update
  gamma: 0.99             # horizon ~100 steps >= the 200-step time limit's useful part
  gae_lambda: 0.95
  n_epochs: 10
  ent_coef: 0.0           # no entropy bonus: the residual should stay small unless it pays
  learning_rate: lin_3e-4
  clip_range: 0.2
  max_grad_norm: 0.5
  vf_coef: 0.5
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  policy_kwargs: "dict(log_std_init=-2, ortho_init=True, net_arch=dict(pi=[128, 128], vf=[128, 128]))"
  env_kwargs:
    residual_scale: 0.5

# Policies learned from the planner (agents/imitation.py:clone_teacher; `train_ppo.py --env-id LEVEL --imitate
# planner --dagger N`, see models/README.md). PPO fine-tunes the clone: a small learning rate and clip range,
# little exploration noise (exp(-3) = 0.05 of the action, i.e. 0.1 of the command at residual_scale=2), so that
# the first updates do not undo the cloning. The residual has the planner's full authority (residual_scale=2, no
# gate); the observation carries the link features and which way round each obstacle (obstacle_side_features).
RedundantAvoidLevel1-v0-residual: &from_planner
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: 'MlpPolicy'
  n_steps: 256
  batch_size: 1024
  gamma: 0.99
  gae_lambda: 0.95
  n_epochs: 5
  ent_coef: 0.0
  learning_rate: lin_5e-5
  clip_range: 0.1
  max_grad_norm: 0.5
  vf_coef: 0.5
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  policy_kwargs: "dict(log_std_init=-3, ortho_init=True, net_arch=dict(pi=[256, 256], vf=[256, 256]))"
  env_kwargs:
    residual_scale: 2.0
    link_features: true
    obstacle_side_features: true
    collision_penalty: 10.0

RedundantAvoidLevel2-v0-residual:
  <<: *from_planner

RedundantAvoidLevel1-v0-joint_velocity: &direct_from_planner
  <<: *from_planner
  env_kwargs:
    link_features: true
    obstacle_side_features: true
    collision_penalty: 10.0

RedundantAvoidLevel2-v0-joint_velocity:
  <<: *direct_from_planner

# Direct PPO in the end_effector action mode (issue: plain RL learns level 0): the action is a Cartesian
# end-effector velocity (max_ee_speed 0.5 per step), redundancy resolved by the env's damped pseudo-inverse, no
# obstacle avoidance in the loop. Episodes last ~16-40 steps, so short rollouts (32 x 128 = 4096 steps per
# update) and gamma 0.98 (horizon ~50 steps); exploration std exp(-1) = 0.37 of the action, i.e. 0.18 per step.
# models/level0_ee_ppo is this entry for 1 M steps, then a resumed 0.5 M with env_kwargs collision_penalty=10,
# proximity_penalty=1, terminate_on_collision=true (models/README.md). The zoo trains stage 1 as:
#   python -m rl_zoo3.train --algo ppo --env RedundantAvoid-v0 --gym-packages redundant_avoid_env \
#       --conf-file agents/hyperparams/ppo.yml --env-kwargs action_mode:"'end_effector'" \
#       -params n_envs:32 n_steps:128 gamma:0.98 \
#       policy_kwargs:"dict(log_std_init=-1.0, ortho_init=True, net_arch=dict(pi=[256, 256], vf=[256, 256]))"
RedundantAvoid-v0-end_effector: &end_effector
  n_envs: 32
  n_timesteps: !!float 1e6  # what models/level0_ee_ppo's stage 1 ran (the lin_ schedules decay over it)
  policy: 'MlpPolicy'
  n_steps: 128
  batch_size: 1024
  gamma: 0.98
  gae_lambda: 0.95
  n_epochs: 10
  ent_coef: 0.0
  learning_rate: lin_3e-4
  clip_range: 0.2
  max_grad_norm: 0.5
  vf_coef: 0.5
  normalize: "{'norm_obs': True, 'norm_reward': False}"
  policy_kwargs: "dict(log_std_init=-1.0, ortho_init=True, net_arch=dict(pi=[256, 256], vf=[256, 256]))"
