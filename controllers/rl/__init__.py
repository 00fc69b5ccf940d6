"""Reinforcement-learning damping policies: training, evaluation, export, controllers.

- :mod:`controllers.rl.train`: ``train(algo, env_id, steps, seed, out)`` (PPO, SAC, TD3
  of stable-baselines3) with periodic evaluation, learning curves and checkpoints;
- :mod:`controllers.rl.evaluate`: deterministic evaluation on fixed scenario seeds;
- :mod:`controllers.rl.export`: policy export without pickle (npz/JSON, numpy forward
  pass, C header);
- :mod:`controllers.rl.policy`: an exported policy as a controller of the plant's
  controller protocol, for the evaluation harness.
"""
