"""The calibration procedures: who is who (READUID), motors, distance tables, on any Backend.

They measure every robot at once with the camera, keep a resumable record in a lab folder
(``session``) and write robot profiles (the ``calibration`` package's data and models).
"""
