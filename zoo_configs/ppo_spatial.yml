# PPO hyperparameters for SpatialMAVSNPolicy (one logit per sub-goal cell), the policy class of the shipped
# model. The shipped model was trained by imitation alone, where only `policy` and `gamma` matter:
# python -m sb3_mavsn.train --config zoo_configs/ppo_spatial.yml --timesteps 0 --imitate-decisions 20000
# The PPO settings (zoo_configs/ppo.yml with a smaller entropy bonus) apply when PPO continues from a clone;
# in a pilot they lowered a clone's SR (0.77 -> 0.57 in 30k decisions), so the shipped model took no PPO step.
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
