"""The side panels (strokes, display toggles, thesis parameters, joints) and the export
dialog."""

from __future__ import annotations

from PySide6 import QtCore, QtGui, QtWidgets
from PySide6.QtCore import Qt

from skeletor_core.params import Params, describe

from . import colors
from .viewport import LAYER_LABELS, LAYERS

#: The thesis parameters the panel offers (group, name), in order; the rest
#: keep their defaults (and can be set from scripts through ``Params``).
MAIN_PARAMS = (
    ("projection", "distance_tolerance"),
    ("smoothing", "angle_deg"),
    ("topology", "split_angle_deg"),
    ("clustering", "max_angle_deg"),
    ("clustering", "overlap_fraction"),
    ("segmentation", "metric"),
    ("skeleton", "dp_split_angle_deg"),
    ("deform", "laplacian"),
)

_LABELS = {
    ("projection", "distance_tolerance"): "Layer distance tolerance δ",
    ("smoothing", "angle_deg"): "Smoothing angle θ",
    ("topology", "split_angle_deg"): "Stroke split angle",
    ("clustering", "max_angle_deg"): "Merge angle",
    ("clustering", "overlap_fraction"): "Merge overlap",
    ("segmentation", "metric"): "Segmentation metric",
    ("skeleton", "dp_split_angle_deg"): "Bone split angle",
    ("deform", "laplacian"): "Laplacian",
}


def _swatch(rgb) -> QtGui.QIcon:
    pix = QtGui.QPixmap(12, 12)
    r, g, b = (round(255 * c) for c in rgb)
    pix.fill(QtGui.QColor(r, g, b))
    return QtGui.QIcon(pix)


class StrokePanel(QtWidgets.QWidget):
    """The strokes in drawing order: select to highlight, delete, clear, undo, redo."""

    selection_changed = QtCore.Signal(list)   # selected stroke indices
    delete_requested = QtCore.Signal(int)
    clear_requested = QtCore.Signal()

    def __init__(self, undo_action: QtGui.QAction, redo_action: QtGui.QAction, parent=None):
        super().__init__(parent)
        self.list = QtWidgets.QListWidget()
        self.list.setSelectionMode(QtWidgets.QAbstractItemView.ExtendedSelection)
        self.list.itemSelectionChanged.connect(self._selected)
        self.list.setToolTip("Select a stroke to highlight its bones; Delete removes it")
        self.empty = QtWidgets.QLabel(
            "No strokes yet.\nIn Sketch mode (S), drag along\neach limb and the spine.")
        self.empty.setAlignment(QtCore.Qt.AlignCenter)
        self.empty.setWordWrap(True)
        self.delete_button = QtWidgets.QPushButton("Delete")
        self.delete_button.setToolTip("Delete the selected strokes (Del)")
        self.delete_button.clicked.connect(self._delete)
        self.clear_button = QtWidgets.QPushButton("Clear all")
        self.clear_button.clicked.connect(self.clear_requested)
        undo = QtWidgets.QToolButton()
        undo.setDefaultAction(undo_action)
        redo = QtWidgets.QToolButton()
        redo.setDefaultAction(redo_action)
        buttons = QtWidgets.QHBoxLayout()
        for w in (self.delete_button, self.clear_button, undo, redo):
            buttons.addWidget(w)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        lay.addWidget(self.empty)
        lay.addWidget(self.list, 1)
        lay.addLayout(buttons)
        self.set_strokes([])

    def sizeHint(self):  # the same with or without strokes, so the view keeps its size
        return QtCore.QSize(240, 420)

    def minimumSizeHint(self):
        return QtCore.QSize(200, 200)

    def set_strokes(self, rows) -> None:
        """Rows of ``(text, rgb or None, hit)``, one per stroke."""
        selected = self.selected()
        self.list.blockSignals(True)
        self.list.clear()
        for i, (text, rgb, hit) in enumerate(rows):
            item = QtWidgets.QListWidgetItem(f"{i + 1}. {text}")
            item.setIcon(_swatch(rgb if rgb is not None else colors.MISSED_COLOUR))
            if not hit:
                item.setForeground(QtGui.QBrush(QtGui.QColor(150, 150, 150)))
            self.list.addItem(item)
            if i in selected:
                item.setSelected(True)
        self.list.blockSignals(False)
        has = bool(rows)
        self.empty.setVisible(not has)
        self.list.setVisible(has)
        self.clear_button.setEnabled(has)
        self.delete_button.setEnabled(has)
        if selected != self.selected():
            self._selected()

    def selected(self) -> list:
        return sorted(self.list.row(item) for item in self.list.selectedItems())

    def _selected(self):
        self.selection_changed.emit(self.selected())

    def _delete(self):
        for row in reversed(self.selected()):
            self.delete_requested.emit(row)


class DisplayPanel(QtWidgets.QWidget):
    """A check box per scene layer."""

    toggled = QtCore.Signal(str, bool)

    def __init__(self, visible: dict, parent=None):
        super().__init__(parent)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        self.boxes = {}
        for name in LAYERS:
            box = QtWidgets.QCheckBox(LAYER_LABELS[name])
            box.setChecked(visible[name])
            box.toggled.connect(lambda on, n=name: self.toggled.emit(n, on))
            lay.addWidget(box)
            self.boxes[name] = box
        lay.addStretch(1)

    def set_checked(self, name: str, on: bool) -> None:
        box = self.boxes[name]
        box.blockSignals(True)
        box.setChecked(on)
        box.blockSignals(False)


class ParamsPanel(QtWidgets.QWidget):
    """The main thesis parameters, each with its section and thesis value, and a reset."""

    edited = QtCore.Signal(str, str, object)   # group, name, value
    reset_requested = QtCore.Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        rows = {(r["group"], r["name"]): r for r in describe(Params())}
        form = QtWidgets.QFormLayout()
        form.setFieldGrowthPolicy(QtWidgets.QFormLayout.AllNonFixedFieldsGrow)
        self.editors = {}
        self._timer = QtCore.QTimer(self)
        self._timer.setSingleShot(True)
        self._timer.setInterval(350)
        self._timer.timeout.connect(self._flush)
        self._dirty = {}
        for key in MAIN_PARAMS:
            row = rows.get(key)
            if row is None:
                continue
            editor = self._editor(row)
            if editor is None:
                continue
            label = QtWidgets.QLabel(f"{_LABELS.get(key, row['name'])} (§{row['section']})")
            tip = f"Thesis §{row['section']}: {row['doc']}"
            thesis = row.get("thesis")
            tip += f"\n\nThesis value: {thesis}" if thesis is not None else \
                "\n\nThe thesis gives no value; this default is ours."
            tip += f"\nDefault: {row['default']}"
            label.setToolTip(tip)
            editor.setToolTip(tip)
            form.addRow(label, editor)
            self.editors[key] = editor
        reset = QtWidgets.QPushButton("Reset to defaults")
        reset.setToolTip("Every parameter back to the thesis default")
        reset.clicked.connect(self.reset_requested)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        lay.addLayout(form)
        lay.addWidget(reset)
        lay.addStretch(1)
        self.reset_button = reset

    def _editor(self, row):
        key = (row["group"], row["name"])
        default = row["default"]
        choices = row.get("choices")
        if choices:
            box = QtWidgets.QComboBox()
            for c in choices:
                box.addItem(str(c), c)
            box.currentIndexChanged.connect(
                lambda _i, k=key, b=box: self._changed(k, b.currentData()))
            return box
        if isinstance(default, bool):
            box = QtWidgets.QCheckBox()
            box.toggled.connect(lambda on, k=key: self._changed(k, on))
            return box
        if isinstance(default, int):
            box = QtWidgets.QSpinBox()
            box.setRange(0, 100000)
            box.valueChanged.connect(lambda v, k=key: self._changed(k, v))
            return box
        if isinstance(default, float):
            box = QtWidgets.QDoubleSpinBox()
            if row["name"].endswith("_deg"):
                box.setRange(0.0, 180.0)
                box.setDecimals(1)
                box.setSingleStep(5.0)
                box.setSuffix("°")
            else:
                box.setRange(0.0, max(10.0, 10 * abs(default)))
                box.setDecimals(3)
                box.setSingleStep(0.05 if default >= 0.05 else 0.001)
            box.valueChanged.connect(lambda v, k=key: self._changed(k, v))
            return box
        return None

    def _changed(self, key, value):
        self._dirty[key] = value
        self._timer.start()

    def _flush(self):
        dirty, self._dirty = self._dirty, {}
        for (group, name), value in dirty.items():
            self.edited.emit(group, name, value)

    def set_params(self, params: Params) -> None:
        """Show ``params`` (without emitting edits)."""
        values = {(r["group"], r["name"]): r["value"] for r in describe(params)}
        for key, editor in self.editors.items():
            editor.blockSignals(True)
            value = values[key]
            if isinstance(editor, QtWidgets.QComboBox):
                editor.setCurrentIndex(max(0, editor.findData(value)))
            elif isinstance(editor, QtWidgets.QCheckBox):
                editor.setChecked(bool(value))
            else:
                editor.setValue(value)
            editor.blockSignals(False)


class JointsPanel(QtWidgets.QWidget):
    """The rig's articulation joints by name (the names the export carries); double-click a
    name to rename it (the rename is saved in the session and survives a rebuild)."""

    #: A joint was renamed: ``(joint index, new name)``.
    renamed = QtCore.Signal(int, str)
    #: A joint was selected in the list (its index, or -1).
    selected = QtCore.Signal(int)

    def __init__(self, parent=None):
        super().__init__(parent)
        lay = QtWidgets.QVBoxLayout(self)
        lay.setContentsMargins(4, 4, 4, 4)
        self.list = QtWidgets.QTreeWidget()
        self.list.setColumnCount(2)
        self.list.setHeaderLabels(["Joint", "Kind"])
        self.list.setRootIsDecorated(True)
        self.list.setEditTriggers(QtWidgets.QAbstractItemView.DoubleClicked |
                                  QtWidgets.QAbstractItemView.EditKeyPressed)
        self.list.itemChanged.connect(self._changed)
        self.list.currentItemChanged.connect(
            lambda item, _: self.selected.emit(-1 if item is None else item.data(0, Qt.UserRole)))
        lay.addWidget(self.list)
        self.hint = QtWidgets.QLabel("Build the rig to see its joints")
        self.hint.setWordWrap(True)
        lay.addWidget(self.hint)
        self._filling = False

    def set_skeleton(self, skeleton) -> None:
        """List the articulation joints as a tree (nodes are not joints of the export)."""
        self._filling = True
        self.list.clear()
        if skeleton is None:
            self.hint.setText("Build the rig to see its joints")
            self._filling = False
            return
        items = {}
        for j in range(skeleton.n_joints):
            if skeleton.kinds[j] == "node" and skeleton.parents[j] >= 0:
                continue
            p = int(skeleton.parents[j])
            while p >= 0 and skeleton.kinds[p] == "node":
                p = int(skeleton.parents[p])
            item = QtWidgets.QTreeWidgetItem([skeleton.names[j], skeleton.kinds[j]])
            item.setData(0, Qt.UserRole, j)
            item.setFlags(item.flags() | Qt.ItemIsEditable)
            item.setIcon(0, _swatch(colors.JOINT_COLOURS.get(skeleton.kinds[j], (1, 1, 1))))
            if p in items:
                items[p].addChild(item)
            else:
                self.list.addTopLevelItem(item)
            items[j] = item
        self.list.expandAll()
        self.list.resizeColumnToContents(0)
        self.hint.setText(f"{len(items)} joints; double-click a name to rename it")
        self._filling = False

    def names(self) -> list:
        """The names listed, top to bottom."""
        out = []
        it = QtWidgets.QTreeWidgetItemIterator(self.list)
        while it.value() is not None:
            out.append(it.value().text(0))
            it += 1
        return out

    def item_of(self, joint: int):
        it = QtWidgets.QTreeWidgetItemIterator(self.list)
        while it.value() is not None:
            if it.value().data(0, Qt.UserRole) == joint:
                return it.value()
            it += 1
        return None

    def _changed(self, item, column: int) -> None:
        if self._filling or column != 0:
            return
        self.renamed.emit(int(item.data(0, Qt.UserRole)), item.text(0))


class ExportDialog(QtWidgets.QDialog):
    """What to export: the file, the pose as an animation, bone nodes, part colours, and the
    character's up and front (glTF's +Y up and +Z front in the file)."""

    def __init__(self, path: str, posed: bool, orientation, parent=None):
        from skeletor_core.types import AXES

        super().__init__(parent)
        self.setWindowTitle("Export rigged glTF")
        form = QtWidgets.QFormLayout(self)
        row = QtWidgets.QHBoxLayout()
        self.path = QtWidgets.QLineEdit(path)
        browse = QtWidgets.QPushButton("Browse…")
        browse.clicked.connect(self._browse)
        row.addWidget(self.path, 1)
        row.addWidget(browse)
        form.addRow("File", row)
        self.animate = QtWidgets.QCheckBox("the pose as an animation from rest "
                                           "(else baked in as shown)")
        self.animate.setEnabled(posed)
        form.addRow("Pose", self.animate)
        self.keep_nodes = QtWidgets.QCheckBox("every bone node as a joint (default: the "
                                              "articulation joints)")
        form.addRow("Joints", self.keep_nodes)
        self.part_colours = QtWidgets.QCheckBox("vertex colours by part (instead of the "
                                                "model's own)")
        form.addRow("Colours", self.part_colours)
        self.up = QtWidgets.QComboBox()
        self.front = QtWidgets.QComboBox()
        for box, value in ((self.up, orientation.up), (self.front, orientation.front)):
            box.addItems(list(AXES))
            box.setCurrentText(value)
        form.addRow("Up in the file", self.up)
        form.addRow("Front in the file", self.front)
        note = QtWidgets.QLabel("Left and right joint names follow up and front; the file "
                                "is written +Y up, facing +Z, as glTF wants.")
        note.setWordWrap(True)
        form.addRow(note)
        buttons = QtWidgets.QDialogButtonBox(QtWidgets.QDialogButtonBox.Save |
                                             QtWidgets.QDialogButtonBox.Cancel)
        buttons.accepted.connect(self._accept)
        buttons.rejected.connect(self.reject)
        form.addRow(buttons)
        self.error = QtWidgets.QLabel()
        self.error.setStyleSheet("color: #c0392b;")
        form.addRow(self.error)

    def _browse(self) -> None:
        path, _ = QtWidgets.QFileDialog.getSaveFileName(
            self, "Export rigged glTF", self.path.text(),
            "Binary glTF (*.glb);;glTF with its buffer (*.gltf)")
        if path:
            self.path.setText(path)

    def _accept(self) -> None:
        if not self.path.text().lower().endswith((".glb", ".gltf")):
            self.error.setText("The file name must end in .glb or .gltf")
            return
        if self.up.currentText()[1] == self.front.currentText()[1]:
            self.error.setText("Up and front must be different axes")
            return
        self.accept()

    def options(self) -> dict:
        return {"path": self.path.text(), "animate": self.animate.isChecked(),
                "keep_nodes": self.keep_nodes.isChecked(),
                "part_colours": self.part_colours.isChecked(),
                "up": self.up.currentText(), "front": self.front.currentText()}
