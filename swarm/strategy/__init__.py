"""The mission: its document (:class:`swarm.strategy.missionfile.MissionResult`, ``mission.json``
written and read back), the whole strategy of Fig. 6 (:func:`swarm.strategy.mission.plan_mission`),
the preflight estimate and the monitor that re-plans as a fire spreads.
"""
