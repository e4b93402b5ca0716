"""The particle study: canonical PSO vs neighbourhood PSO under measurement noise."""
