"""RL damping studies (train policies on the envs, compare with LQR/LQG and passive designs)."""
