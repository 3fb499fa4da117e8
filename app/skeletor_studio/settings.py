"""Where the app keeps its settings (recent files) and autosaves.

By default: Qt's per-user locations.  ``SKELETOR_STUDIO_HOME`` (or the
``home`` argument) puts both in one folder instead, which is what the tests,
the screenshot script and the benchmark use so they never touch the user's
own settings.
"""

from __future__ import annotations

import os

from PySide6 import QtCore

ORGANIZATION = "Skeletor"
APPLICATION = "Skeletor Studio"
MAX_RECENT = 8


class Settings:
    """Recent files and the autosave folder.

    Parameters
    ----------
    home : str, optional
        A folder for the settings file and the autosaves.
    """

    def __init__(self, home: str | None = None):
        home = home or os.environ.get("SKELETOR_STUDIO_HOME") or None
        if home:
            os.makedirs(home, exist_ok=True)
            self.qsettings = QtCore.QSettings(os.path.join(home, "settings.ini"),
                                              QtCore.QSettings.IniFormat)
            self.autosave_dir = os.path.join(home, "autosave")
        else:
            self.qsettings = QtCore.QSettings(QtCore.QSettings.IniFormat,
                                              QtCore.QSettings.UserScope, ORGANIZATION,
                                              APPLICATION)
            data = QtCore.QStandardPaths.writableLocation(
                QtCore.QStandardPaths.AppDataLocation)
            self.autosave_dir = os.path.join(data or os.path.expanduser("~/.skeletor-studio"),
                                             "autosave")

    def recent_files(self) -> list[str]:
        value = self.qsettings.value("recent_files", [])
        if isinstance(value, str):
            value = [value]
        return [p for p in (value or []) if isinstance(p, str)]

    def add_recent(self, path: str) -> list[str]:
        path = os.path.abspath(path)
        files = [p for p in self.recent_files() if p != path]
        files.insert(0, path)
        del files[MAX_RECENT:]
        self.qsettings.setValue("recent_files", files)
        self.qsettings.sync()
        return files

    def clear_recent(self) -> None:
        self.qsettings.setValue("recent_files", [])
        self.qsettings.sync()

    def value(self, key: str, default=None):
        return self.qsettings.value(key, default)

    def set_value(self, key: str, value) -> None:
        self.qsettings.setValue(key, value)
