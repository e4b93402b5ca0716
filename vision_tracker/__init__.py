"""AprilTag detection, arena mapping (pixels -> mm) and multi-robot tracking.

A leaf package (it imports nothing else of the station). Modules:

- ``frames``: the ``Frame`` (grey image, ``t_s`` seconds, index) and the frame contract: any
  iterator may feed the tracker with ``Frame`` objects, objects having ``image`` (uint8
  H x W or H x W x 3) and ``t_s`` attributes, or ``(image, t_s)`` pairs;
- ``sources``: camera devices, stream URLs, video files, image folders, iterators;
- ``detections``: the one detection type (ids, corners px) and how two sets combine;
- ``tag_detector``: ``TagDetector``: cv2.aruco, AprilTag 3 or both (``auto``), whole frame or
  regions; ``aruco`` and ``apriltag3`` hold the two detectors, ``corners`` the edge-fitted
  sub-pixel corners;
- ``layout``: the thesis arena's size and corner-tag defaults (ids, size, inset), one home;
- ``arena``: corner-tag homography, lens undistortion, parallax, calibration files;
- ``intrinsics``: camera matrix and distortion from ChArUco board views;
- ``roster``: tag id -> kilo uid and heading offset;
- ``tracker``: poses through missed frames, jump rejection, lost and re-acquired robots;
- ``pipeline``: frames in, ``TrackedFrame`` stream and trajectory table out.
"""
