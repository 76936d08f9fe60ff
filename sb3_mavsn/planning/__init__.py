"""The low level of the hierarchical decision: breadth-first search on an agent's own occupancy
map, the Found/Done rules and the macro step that runs every agent's low level in lock-step."""
