"""Motor calibration, distance tables, camera/arena calibration and robot profiles."""
