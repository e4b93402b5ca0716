"""Running a study's seeded chunks of runs: in this process, in local processes, or as Ray tasks."""
