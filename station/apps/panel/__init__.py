"""The control panel: a local web page over the Backend interface (``kilostation panel``).

``connect`` opens the backend the user named (and lists the serial ports), ``session`` drives
it from one thread and keeps the log and the state every tab shows, ``view`` turns the
camera's frames into what a tab draws, ``server`` serves the page and its websocket.
"""
