"""Training: configs and presets, GC-PPO and GCSL (Alg. 1, 2), primitives, checkpoints,
sanity numbers.
"""
