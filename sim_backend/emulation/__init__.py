"""Emulated Kilobots: an ATmega328P per robot (simavr) running the exact uploaded bytes."""
