"""The main window's transport, marks, positions and the shortcut sheet (a mixin of MainWindow).

Every slot does nothing without an open project, so the actions can exist
(and be listed in Help > Keyboard shortcuts) before one is open.
"""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtGui import QKeySequence
from PySide6.QtWidgets import QDialog, QHeaderView, QTableWidget, QTableWidgetItem, QVBoxLayout

from vdub_studio.core.timecode import parse_position
from vdub_studio.gui.event_list import event_counts
from vdub_studio.gui.navigation import next_edit
from vdub_studio.gui.time_display import ask_position, format_seconds, position_text


class TransportActions:
    """Slots of the Playback menu and the time display; mixed into :class:`MainWindow`."""

    def transport_call(self, name: str, *args) -> None:
        """Call a Transport method when a project is open (the actions exist before one is)."""
        if self.transport is not None:
            getattr(self.transport, name)(*args)

    def review_call(self, name: str, *args) -> None:
        """Call a ReviewView method when a project is open."""
        if self.review is not None:
            getattr(self.review, name)(*args)

    def frame_mouth(self) -> None:
        """Z: frame the tracked mouth in every viewer (and follow it); say so when nothing is tracked yet."""
        if self.review is not None and not self.review.frame_mouth():
            self.statusBar().showMessage("no tracked mouth in this frame yet (analyse first, Ctrl+R)", 4000)

    def go_to_frame(self, frame: int) -> None:
        """Home (0) / End (-1: the last frame), with playback stopped."""
        if self.model is None:
            return
        self.transport.pause()
        self.model.set_frame(frame if frame >= 0 else self.model.timebase.n_frames - 1)

    def go_to_edit(self, direction: int) -> None:
        """Up / Down: the playhead to the previous / next event edge (an NLE's previous / next edit)."""
        if self.model is None:
            return
        tb = self.model.timebase
        f = next_edit(self.session.project.events, self.model.frame, direction, float(tb.fps), tb.n_frames)
        if f is None:
            self.statusBar().showMessage("no event " + ("after" if direction > 0 else "before") + " the playhead", 3000)
            return
        self.transport.pause()
        self.model.set_frame(f)

    def go_to_mark(self, which: str) -> None:
        """Shift+I / Shift+O: the playhead to the in mark, or to the last frame inside the out mark."""
        if self.model is None:
            return
        t = self.model.mark_in if which == "in" else self.model.mark_out
        if t is None:
            self.statusBar().showMessage(f"no {which} mark (press {'I' if which == 'in' else 'O'} to set it)", 3000)
            return
        self.transport.pause()
        frame = self.model.timebase.frame_at(t + 1e-6) if which == "in" else self.model.timebase.frame_at(t - 1e-6)
        self.model.set_frame(frame)

    def play_marked(self) -> None:
        """Alt+/: play from the in mark to the out mark."""
        if self.transport is not None and not self.transport.play_marked():
            self.statusBar().showMessage("set an in mark (I) or an out mark (O) first", 3000)

    def go_to_dialog(self) -> None:
        """Ctrl+G: ask for a timecode, a frame number or seconds, and go there."""
        if self.model is None:
            return
        try:
            frame = ask_position(self, self.model, self.settings.time_display)
        except ValueError as exc:
            self.statusBar().showMessage(str(exc), 6000)
            return
        if frame is not None:
            self.go_to_frame(max(frame, 0))

    def go_to_position(self, text: str) -> bool:
        """Go to what was typed (the dialog's work, callable from tests and scripts)."""
        try:
            frame = parse_position(text, self.model.timebase.fps, start_frame=self.model.tc_start)
        except ValueError as exc:
            self.statusBar().showMessage(str(exc), 6000)
            return False
        self.go_to_frame(max(frame, 0))
        return True

    def set_time_display(self, mode: str) -> None:
        """Timecode, frames or seconds: the status bar and the ruler."""
        self.settings.time_display = mode
        act = self.time_actions.get(mode)
        if act is not None and not act.isChecked():
            act.setChecked(True)
        if self.timeline is not None:
            self.timeline.ruler.formatter = lambda t: format_seconds(self.model, t, mode)
            self.timeline.ruler.picture = None
            self.timeline.ruler.update()
        self._show_frame(self.model.playhead if self.model is not None else 0.0)

    def _show_frame(self, _t: float) -> None:
        if self.model is not None:
            self.frame_label.setText(position_text(self.model, self.settings.time_display))

    def shortcut_rows(self) -> list[tuple[str, str, str]]:
        """(menu, action, keys) of every action that has a shortcut, in menu order."""
        rows = []
        for top in self.menuBar().actions():
            menu = top.menu()
            if menu is None:
                continue
            stack = [(top.text().replace("&", ""), menu)]
            while stack:
                name, m = stack.pop(0)
                for act in m.actions():
                    if act.menu() is not None:
                        stack.append((f"{name} > {act.text().replace('&', '')}", act.menu()))
                    elif act.shortcuts():
                        keys = ", ".join(k.toString(QKeySequence.SequenceFormat.NativeText) for k in act.shortcuts())
                        rows.append((name, act.text().replace("&", ""), keys))
        return rows

    def show_shortcuts(self) -> QDialog:
        """Help > Keyboard shortcuts: every key of the window, by menu."""
        dlg = QDialog(self)
        dlg.setWindowTitle("Keyboard shortcuts")
        dlg.setAttribute(Qt.WidgetAttribute.WA_DeleteOnClose)
        rows = self.shortcut_rows()
        table = QTableWidget(len(rows), 3)
        table.setHorizontalHeaderLabels(["menu", "action", "keys"])
        for i, row in enumerate(rows):
            for j, text in enumerate(row):
                table.setItem(i, j, QTableWidgetItem(text))
        table.verticalHeader().hide()
        table.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeMode.ResizeToContents)
        table.setEditTriggers(QTableWidget.EditTrigger.NoEditTriggers)
        lay = QVBoxLayout(dlg)
        lay.addWidget(table)
        dlg.resize(560, 640)
        dlg.open()
        self.shortcuts_dialog = dlg
        return dlg

    def _show_verified(self) -> None:
        v, n = event_counts(self.session.project.events) if self.session is not None else (0, 0)
        self.verified_label.setText(f"{v} of {n} verified" if n else "no events yet")

    def _show_play_state(self) -> None:
        t = self.transport
        if t is None:
            self.play_label.setText("")
            return
        speed = getattr(t, "speed", 1.0)
        act = getattr(self, "speed_actions", {}).get(speed)
        if act is not None and not act.isChecked():
            act.setChecked(True)     # the Playback menu shows the speed in use
        state = "playing" if t.playing else "paused"
        if t.playing and t.direction < 0:
            state = "playing backward"
        self.play_label.setText(state + (f" {speed:g}x" if speed != 1.0 else ""))

    def _toggle_loop(self, on: bool) -> None:
        if self.transport is not None:
            self.transport.loop = bool(on)

    def set_review_mode(self, mode: str) -> None:
        if self.review is not None:
            self.review.set_mode(mode)
        act = self.layout_actions.get(mode)
        if act is not None and not act.isChecked():
            act.setChecked(True)
