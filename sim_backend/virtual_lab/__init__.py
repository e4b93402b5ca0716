"""The virtual lab: a virtual OHC on a pty with virtual robots (kilolib's state machine and
bootloader); the "physical" world and the virtual camera live beside it."""
