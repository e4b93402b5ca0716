"""The virtual lab: a stand-in for the physical lab that the real backend drives unchanged.

``ohc``, ``firmware``, ``bootloader``, ``robot``: a virtual OHC on a pty and robots with
kilolib's state machine and bootloader; ``live``, ``truths``, ``robot_senses``: the physical
world with each robot's hidden truths and what its sensors report; ``camera``,
``camera_sensor``, ``live_camera``, ``stream``: the virtual camera and its MJPEG stream;
``lab`` and ``labfile``: a whole lab started in a process and the file that describes it.
"""
