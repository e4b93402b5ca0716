"""The virtual lab: a virtual OHC on a pty, a "physical" world with per-robot quirks, a virtual camera."""
