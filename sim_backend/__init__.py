"""Everything simulated: the particle study, the Kilobot world, the virtual lab."""
