"""One leg: the PSO leg planner, coarse-to-fine on large DEMs, the energy of a flight, the one
leg pipeline (:func:`swarm.planning.legs.plan_one_leg`, which the mission, the order and the
dispatch all call) and the locator's visiting order.
"""
