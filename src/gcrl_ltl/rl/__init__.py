"""The RL core: networks, Adam, distributions, losses, GAE, rollouts, PPO, the episode
wrappers.
"""
