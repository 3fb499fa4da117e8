"""Skeletor Studio, the desktop app: a PySide6 window over a VTK viewport.

The rigging itself is :mod:`skeletor_core`, which never imports this package;
the window listens to the core's session model and draws what it says.
"""
