"""AprilTag detection, arena mapping (pixels -> mm) and multi-robot tracking."""
