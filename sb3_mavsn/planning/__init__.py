"""The low-level planner: breadth-first search on an agent's own occupancy map."""
