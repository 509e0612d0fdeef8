"""Goals and values: the goal-conditioned env, V / Q / 𝒱 queries, 𝒱's inputs and its
regression (Eq. 5).
"""
