"""fleet: the offboard side: formation laws (pure), trajectories, scenarios, batch simulation, agents."""
