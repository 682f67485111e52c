"""The agents (robot, operator) and the one interface both transports use."""
