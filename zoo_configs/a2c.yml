# RL-Zoo-format A2C hyperparameters for the registered MAVSN ids (learning rate and gamma from the paper).
# python -m rl_zoo3.train --algo a2c --env MAVSN-v0 --gym-packages sb3_mavsn -conf zoo_configs/a2c.yml
MAVSN-v0: &mavsn
  policy: sb3_mavsn.policies.MAVSNPolicy  # sb3_mavsn.policies.SpatialMAVSNPolicy: one logit per map cell
  n_timesteps: 200000
  n_envs: 4
  learning_rate: 0.0001
  gamma: 0.99
  n_steps: 16
  ent_coef: 0.01

MAVSN-Apartments-v0:
  <<: *mavsn
