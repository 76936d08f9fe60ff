# RL-Zoo-format PPO hyperparameters for the registered MAVSN ids.
# Adam with learning rate 1e-4 and gamma 0.99 follow the paper; the rest is sized for a CPU. From scratch the
# dense MAVSNPolicy trains faster and better in the short default run (SR 85 against 70 with SpatialMAVSNPolicy,
# 20 tasks, N = 3); the shipped policy is SpatialMAVSNPolicy trained by imitation (see the README).
# python -m rl_zoo3.train --algo ppo --env MAVSN-v0 --gym-packages sb3_mavsn -conf zoo_configs/ppo.yml
MAVSN-v0: &mavsn
  policy: sb3_mavsn.policies.MAVSNPolicy  # sb3_mavsn.policies.SpatialMAVSNPolicy: one logit per map cell
  n_timesteps: 200000
  n_envs: 4
  learning_rate: 0.0001
  gamma: 0.99
  n_steps: 64
  batch_size: 128
  n_epochs: 4
  gae_lambda: 0.95
  ent_coef: 0.01
  clip_range: 0.2

MAVSN-Apartments-v0:
  <<: *mavsn
