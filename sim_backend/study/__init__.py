"""The robot-level study: the four controllers under communication and distance noise."""
