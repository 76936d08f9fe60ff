# RL-Zoo-format PPO hyperparameters for the registered MAVSN ids.
# Adam with learning rate 1e-4 and gamma 0.99 follow the paper; the rest is sized for a CPU. The policy scores
# every sub-goal cell with convolutions (SpatialMAVSNPolicy); MAVSNPolicy is the dense-head variant.
# python -m rl_zoo3.train --algo ppo --env MAVSN-v0 --gym-packages sb3_mavsn -conf zoo_configs/ppo.yml
MAVSN-v0: &mavsn
  policy: sb3_mavsn.policies.SpatialMAVSNPolicy  # or sb3_mavsn.policies.MAVSNPolicy (dense heads)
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
