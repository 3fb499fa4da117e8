"""Change events of the core's models: plain callbacks, no Qt.

A model owns an :class:`EmitterGroup` with one :class:`EventEmitter` per
kind of change, as napari's layers do (``layer.events.data``)::

    session.events.strokes_changed.connect(redraw_strokes)
    session.events.connect(log)               # every kind of change

A callback gets one :class:`Event` (``event.type``, ``event.source``) and
reads what it needs from the model; the model never knows who listens, so
the same object drives the Qt window, the tests and scripts.  Callbacks run
in the thread that changed the model, in the order they were connected; a
GUI that lets a worker thread change a model hands the call on to its GUI
thread itself (the app does it with a queued Qt signal).
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass

__all__ = ["EmitterGroup", "Event", "EventEmitter"]


@dataclass(frozen=True, eq=False)
class Event:
    """One change of a model.

    Attributes
    ----------
    type : str
        What changed, the emitter's name (``"strokes_changed"``...).
    source : object
        The model that changed.
    """

    type: str
    source: object


class EventEmitter:
    """The callbacks of one kind of change.

    Parameters
    ----------
    source : object
        The model, passed on in each :class:`Event`.
    type : str
        The kind of change.
    """

    def __init__(self, source, type: str):
        self.source = source
        self.type = type
        self._callbacks: list = []
        self._blocked = 0

    @property
    def callbacks(self) -> tuple:
        """The connected callbacks, in calling order."""
        return tuple(self._callbacks)

    def connect(self, callback):
        """Call ``callback(event)`` on every change; returns it (usable as a decorator).

        Connecting the same callback twice connects it once.
        """
        if not callable(callback):
            raise TypeError(f"callback must be callable, got {type(callback).__name__}")
        if callback not in self._callbacks:
            self._callbacks.append(callback)
        return callback

    def disconnect(self, callback=None) -> None:
        """Stop calling ``callback`` (every callback when omitted); unknown ones are ignored."""
        if callback is None:
            self._callbacks.clear()
        elif callback in self._callbacks:
            self._callbacks.remove(callback)

    def __call__(self) -> None:
        """Tell every callback about the change (nothing while :meth:`blocked`).

        Every callback runs even when an earlier one raises; the first error
        is raised again once all have run, so one broken view neither hides
        the change from the others nor goes unnoticed.
        """
        if self._blocked:
            return
        event = Event(self.type, self.source)
        error = None
        for callback in tuple(self._callbacks):
            try:
                callback(event)
            except Exception as exc:  # noqa: BLE001 (raised again below)
                error = error or exc
        if error is not None:
            raise error

    @contextmanager
    def blocked(self):
        """A ``with`` block in which this emitter tells nobody."""
        self._blocked += 1
        try:
            yield self
        finally:
            self._blocked -= 1


class EmitterGroup:
    """A model's emitters, one attribute per kind of change.

    Parameters
    ----------
    source : object
        The model.
    names : sequence of str
        The kinds of change, each an attribute holding its :class:`EventEmitter`.
    """

    def __init__(self, source, names):
        self.source = source
        self._emitters = {}
        for name in names:
            if not name.isidentifier() or name.startswith("_") or hasattr(self, name):
                raise ValueError(f"event name {name!r} must be a public identifier that "
                                 "is not an attribute of EmitterGroup")
            self._emitters[name] = EventEmitter(source, name)
            setattr(self, name, self._emitters[name])

    @property
    def names(self) -> tuple:
        return tuple(self._emitters)

    def __getitem__(self, name: str) -> EventEmitter:
        return self._emitters[name]

    def __iter__(self):
        return iter(self._emitters.values())

    def connect(self, callback):
        """Call ``callback(event)`` on every kind of change; returns it."""
        for emitter in self:
            emitter.connect(callback)
        return callback

    def disconnect(self, callback=None) -> None:
        """Stop calling ``callback`` (every callback when omitted) for every kind."""
        for emitter in self:
            emitter.disconnect(callback)

    @contextmanager
    def blocked(self):
        """A ``with`` block in which no emitter of the group tells anybody."""
        for emitter in self:
            emitter._blocked += 1
        try:
            yield self
        finally:
            for emitter in self:
                emitter._blocked -= 1
