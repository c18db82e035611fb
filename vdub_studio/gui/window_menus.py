"""The main window's menus, actions and toolbar (declarative: every slot is a window method).

Keyboard habits: Praat and Aegisub for the timeline keys (its Timeline menu),
NLEs for the transport (Space, Left/Right, Shift for 10 frames, L to loop).
Every shortcut is a window shortcut, so it works wherever the focus is except
inside a text field, which keeps its own keys.
"""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QKeySequence

from vdub_studio.gui.about_dialog import show_about
from vdub_studio.gui.consent_dialog import edit_consent
from vdub_studio.gui.review.viewers import MODES
from vdub_studio.gui.timeline.view import KEY_ACTIONS as TIMELINE_KEYS


def add_action(win, menu, text: str, slot, shortcut=None, *, checkable: bool = False) -> QAction:
    """An action of ``win`` in ``menu``; its shortcut (one key, or a tuple of them) works anywhere in the window."""
    act = QAction(text, win)
    if shortcut is not None:
        keys = shortcut if isinstance(shortcut, (tuple, list)) else (shortcut,)
        act.setShortcuts([QKeySequence(k) for k in keys])
        act.setShortcutContext(Qt.ShortcutContext.WindowShortcut)
    act.setCheckable(checkable)
    act.triggered.connect(slot)
    menu.addAction(act)
    win.addAction(act)
    return act


def build_menus(win) -> None:
    """Menus, actions and the main toolbar of ``win``; the actions land on ``win.act_*`` and friends."""
    mb = win.menuBar()
    f = mb.addMenu("&File")
    win.act_new = add_action(win, f, "&New project...", win.new_project_dialog, QKeySequence.StandardKey.New)
    win.act_open = add_action(win, f, "&Open project...", win.open_dialog, QKeySequence.StandardKey.Open)
    win.recent_menu = f.addMenu("Open &recent")
    win.act_save = add_action(win, f, "&Save", win.save, QKeySequence.StandardKey.Save)
    win.act_save_as = add_action(win, f, "Save &as...", win.save_as_dialog, QKeySequence.StandardKey.SaveAs)
    f.addSeparator()
    win.act_analyse = add_action(win, f, "&Analyse", win.analyse, "Ctrl+R")
    win.act_export = add_action(win, f, "&Export...", win.export_dialog, "Ctrl+E")
    win.act_tg_import = add_action(win, f, "Import TextGrid...", win.import_textgrid_dialog)
    win.act_tg_export = add_action(win, f, "Export TextGrid...", win.export_textgrid_dialog)
    win.act_consent = add_action(win, f, "&Consent records...", lambda: edit_consent(win))
    f.addSeparator()
    add_action(win, f, "&Quit", win.close, QKeySequence.StandardKey.Quit)
    win.edit_menu = mb.addMenu("&Edit")
    win.undo_placeholder = win.edit_menu.addAction("Undo")
    win.undo_placeholder.setEnabled(False)

    v = mb.addMenu("&View")
    win.layout_actions = {}
    for i, mode in enumerate(MODES, start=1):
        label = "A/B" if mode == "ab" else mode.replace("_", " ").capitalize()
        win.layout_actions[mode] = add_action(win, v, label, lambda _=False, m=mode: win.set_review_mode(m),
                                              f"Ctrl+{i}")
    add_action(win, v, "A/B flip", lambda: win.review and win.review.flip(), "F")
    win.overlay_actions = {}
    for name, text in (("landmarks", "Landmarks overlay"), ("mesh", "Mesh wire overlay"),
                       ("mask", "Mouth mask overlay")):
        win.overlay_actions[name] = add_action(
            win, v, text, lambda on, n=name: win.review and win.review.set_overlay(n, on), checkable=True)
    win.act_landmarks = win.overlay_actions["landmarks"]
    v.addSeparator()
    for dock in win.docks.values():
        v.addAction(dock.toggleViewAction())

    p = mb.addMenu("&Playback")
    win.act_play = add_action(win, p, "Play / pause", lambda: win.transport and win.transport.toggle(),
                              Qt.Key.Key_Space)
    win.act_next = add_action(win, p, "Next frame", lambda: win.transport and win.transport.step(1),
                              Qt.Key.Key_Right)
    win.act_prev = add_action(win, p, "Previous frame", lambda: win.transport and win.transport.step(-1),
                              Qt.Key.Key_Left)
    add_action(win, p, "Forward 10 frames", lambda: win.transport and win.transport.step(10), "Shift+Right")
    add_action(win, p, "Back 10 frames", lambda: win.transport and win.transport.step(-10), "Shift+Left")
    win.act_loop = add_action(win, p, "Loop selection", win._toggle_loop, "L", checkable=True)
    for speed in (1.0, 0.5, 0.25):
        add_action(win, p, f"Speed {speed:g}x", lambda _=False, s=speed: win.transport and win.transport.set_speed(s))

    t = mb.addMenu("&Timeline")
    win.timeline_actions = {}
    for text, keys, method in TIMELINE_KEYS:
        win.timeline_actions[method] = add_action(
            win, t, text, lambda _=False, m=method: win.timeline and getattr(win.timeline, m)(), keys)
    t.addSeparator()
    add_action(win, t, "Zoom to whole shot", lambda: win.model and win.model.set_window(0, win.model.duration))

    win.act_about = add_action(win, mb.addMenu("&Help"), "&About VDub Studio", lambda: show_about(win))

    tb = win.addToolBar("Main")
    tb.setObjectName("toolbar_main")
    for act in (win.act_open, win.act_save, win.act_analyse, win.act_export):
        tb.addAction(act)
    tb.addSeparator()
    for act in (win.act_prev, win.act_play, win.act_next, win.act_loop):
        tb.addAction(act)
    tb.addSeparator()
    for mode in MODES:
        tb.addAction(win.layout_actions[mode])
    win._rebuild_recent()
    win._set_enabled(False)
