"""The vectorised Kilobot world: motion, contacts, light fields, communication, configuration.

State arrays are shaped (runs, robots); one tick advances every robot of every run. See
``world.World`` for the entry point and ``sim_backend.controllers.interface`` for the
controller interface that programs are written against.
"""
