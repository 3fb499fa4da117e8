"""Errors the core raises for bad input.

Every error carries a message meant for a person: it names the file (when there
is one), the field or parameter, and what is wrong with it.  The command-line
rigger prints ``str(error)`` as one line and exits with status 2; the app shows
it in its status bar or a dialog.
"""

from __future__ import annotations


class SkeletorError(Exception):
    """Base class of every input error the core raises on purpose."""


class MeshLoadError(SkeletorError):
    """A mesh file cannot be used (unreadable, empty, no faces, NaNs...)."""


class SketchFormatError(SkeletorError):
    """A sketch-session file does not follow ``skeletor-sketch/1``."""


class PoseFormatError(SkeletorError):
    """A pose file does not follow ``skeletor-pose/1``."""


class RigError(SkeletorError):
    """A pipeline stage cannot produce a result from its (valid) input.

    For example a sketch whose strokes all miss the mesh gives no reference
    bone, so there is nothing to segment.
    """


class SessionRigError(RigError, SketchFormatError):
    """A field of a well-formed session that does not fit the rig built from it.

    For example ``joint_names`` renaming a joint to the name another joint
    of this rig has: the file reads, and only the rig shows the clash.  The
    message names the field; whoever knows the session's file (the
    command-line rigger) puts its name in front.
    """


class GltfError(SkeletorError):
    """A glTF file cannot be read as a rigged mesh."""


class OutputError(SkeletorError):
    """An output file cannot be written (no such folder, no permission, disk full...)."""
