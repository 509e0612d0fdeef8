"""The acting agent: plans from the planner, the reach-avoid rule (Fig. 5), tracked
execution, holding.
"""
