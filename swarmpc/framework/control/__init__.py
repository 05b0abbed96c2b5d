"""The control: one UAV's MPC controller, the swarm controller over it, priorities and the
closed-loop simulator. Imports the core and the mission."""
