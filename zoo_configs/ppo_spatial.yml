# PPO hyperparameters for SpatialMAVSNPolicy (one logit per sub-goal cell), the policy class of the shipped
# model. The shipped model was trained by imitation alone (--timesteps 0, see the README and its model card);
# the PPO settings below (lr 1e-4, gamma 0.99 as the paper; small entropy bonus so that a cloned policy is not
# flattened) apply when PPO continues from the clone.
# python -m sb3_mavsn.train --config zoo_configs/ppo_spatial.yml --imitate-decisions 20000 --imitate-rounds 4
MAVSN-v0: &mavsn
  policy: sb3_mavsn.policies.SpatialMAVSNPolicy
  n_timesteps: 200000
  n_envs: 4
  learning_rate: 0.0001
  gamma: 0.99
  n_steps: 64
  batch_size: 128
  n_epochs: 4
  gae_lambda: 0.95
  ent_coef: 0.001
  clip_range: 0.2

MAVSN-Apartments-v0:
  <<: *mavsn
