"""The bundled model (``mannequin.obj`` and its sketch session), shipped as package data.

Installed as ``skeletor_studio.resources``; read it with :func:`skeletor_studio.main.resource`.
"""
