"""The PC -> overhead-controller (OHC) serial protocol and the robots' message formats."""
