"""The control: one UAV's MPC controller (uav_controller), what it publishes and reads
(exchange: records, plans, priority claims), the swarm controller over it, priorities and the
closed-loop simulator. Imports the core and the mission."""
