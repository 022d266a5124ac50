"""Reinforcement learning: TD3, the replay buffer, checkpoints, the training and evaluation loops, metrics."""
