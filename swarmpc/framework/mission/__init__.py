"""The mission: what the swarm is asked to fly (virtual leader, formation schedule, link
faults and their margins, workspace bounds). Imports only the core."""
