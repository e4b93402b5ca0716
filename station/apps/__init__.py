"""The applications on top: the ``kilostation`` command line, its commands, and the web panel.

``cli`` and ``commands``: thin commands (one module each, none importing another) over the
procedures; ``panel``: the local web page over a Backend; ``options``, ``interrupts`` and
``progress``: what every command shares (checked numbers, Ctrl-C, progress bars).
"""
