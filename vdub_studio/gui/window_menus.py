"""The main window's menus, actions and toolbar (declarative: every slot is a window method).

Keyboard habits: an NLE's (DaVinci Resolve, Avid) for the transport and
marks - Space, J/K/L shuttle, I/O, Home/End, Up/Down to the previous/next
event edge, Ctrl+G go to timecode - and Praat / Aegisub for the timeline's
event keys (its Timeline menu), which stay off every key of the transport.
Every shortcut is a window shortcut, so it works wherever the focus is except
inside a text field, which keeps its own keys.
"""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtGui import QAction, QActionGroup, QKeySequence

from vdub_studio.gui.about_dialog import show_about
from vdub_studio.gui.consent_dialog import edit_consent
from vdub_studio.gui.review.viewers import MODES
from vdub_studio.gui.time_display import TIME_MODES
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
    win.act_open_reel = add_action(win, f, "Open r&eel...", win.open_reel_dialog, "Ctrl+Shift+O")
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
    modes = QActionGroup(win)   # the menu and the toolbar show which layout is on
    for i, mode in enumerate(MODES, start=1):
        label = "A/B" if mode == "ab" else mode.replace("_", " ").capitalize()
        win.layout_actions[mode] = add_action(win, v, label, lambda _=False, m=mode: win.set_review_mode(m),
                                              f"Ctrl+{i}", checkable=True)
        modes.addAction(win.layout_actions[mode])
    win.layout_actions[MODES[0]].setChecked(True)
    add_action(win, v, "A/B flip", lambda: win.review and win.review.flip(), "F")
    win.overlay_actions = {}
    for name, text in (("landmarks", "Landmarks overlay"), ("mesh", "Mesh wire overlay"),
                       ("mask", "Mouth mask overlay")):
        win.overlay_actions[name] = add_action(
            win, v, text, lambda on, n=name: win.review and win.review.set_overlay(n, on), checkable=True)
    win.act_landmarks = win.overlay_actions["landmarks"]
    z = v.addMenu("Viewer &zoom")
    rv = win.review_call
    add_action(win, z, "Frame the mouth (follows it)", win.frame_mouth, "Z")
    add_action(win, z, "Fit whole frame", lambda: rv("fit"), "Shift+Z")
    add_action(win, z, "Zoom in", lambda: rv("zoom_by", 1.5), ("Ctrl++", "Ctrl+="))
    add_action(win, z, "Zoom out", lambda: rv("zoom_by", 1 / 1.5), "Ctrl+-")
    for ratio in (1, 2, 4):
        add_action(win, z, f"{ratio}:1 pixels", lambda _=False, r=ratio: rv("set_pixel_ratio", float(r)),
                   f"Ctrl+Alt+{ratio}")
    v.addSeparator()
    for dock in win.docks.values():
        v.addAction(dock.toggleViewAction())
    win.act_reset_layout = add_action(win, v, "Reset layout", win.reset_layout)

    v.addSeparator()
    tm = v.addMenu("&Time display")
    group = QActionGroup(win)
    win.time_actions = {}
    for mode, text in TIME_MODES:
        act = add_action(win, tm, text, lambda _=False, m=mode: win.set_time_display(m), checkable=True)
        group.addAction(act)
        win.time_actions[mode] = act
    win.time_actions.get(win.settings.time_display, win.time_actions["timecode"]).setChecked(True)

    p = mb.addMenu("&Playback")
    tr = win.transport_call
    win.act_play = add_action(win, p, "Play / pause", lambda: tr("toggle"), "Space")
    add_action(win, p, "Play backward (again: faster)", lambda: tr("shuttle", -1), "J")
    add_action(win, p, "Stop", lambda: tr("pause"), "K")
    add_action(win, p, "Play forward (again: faster)", lambda: tr("shuttle", 1), "L")
    p.addSeparator()
    win.act_next = add_action(win, p, "Next frame", lambda: tr("step", 1), "Right")
    win.act_prev = add_action(win, p, "Previous frame", lambda: tr("step", -1), "Left")
    add_action(win, p, "Forward 10 frames", lambda: tr("step", 10), "Shift+Right")
    add_action(win, p, "Back 10 frames", lambda: tr("step", -10), "Shift+Left")
    add_action(win, p, "First frame", lambda: win.go_to_frame(0), "Home")
    add_action(win, p, "Last frame", lambda: win.go_to_frame(-1), "End")
    add_action(win, p, "Previous event edge", lambda: win.go_to_edit(-1), ("Up", "Alt+Left"))
    add_action(win, p, "Next event edge", lambda: win.go_to_edit(1), ("Down", "Alt+Right"))
    add_action(win, p, "Go to timecode...", win.go_to_dialog, "Ctrl+G")
    p.addSeparator()
    add_action(win, p, "Mark in", lambda: win.model and win.model.set_in(), "I")
    add_action(win, p, "Mark out", lambda: win.model and win.model.set_out(), "O")
    add_action(win, p, "Go to in", lambda: win.go_to_mark("in"), "Shift+I")
    add_action(win, p, "Go to out", lambda: win.go_to_mark("out"), "Shift+O")
    add_action(win, p, "Clear in and out", lambda: win.model and win.model.clear_marks(), "Alt+X")
    win.act_play_marked = add_action(win, p, "Play in to out", win.play_marked, "Alt+/")
    win.act_loop = add_action(win, p, "Loop selection", win._toggle_loop, "Ctrl+/", checkable=True)
    p.addSeparator()
    speeds = QActionGroup(win)
    win.speed_actions = {}
    for speed in (1.0, 0.5, 0.25):
        act = add_action(win, p, f"Speed {speed:g}x", lambda _=False, s=speed: tr("set_speed", s), checkable=True)
        speeds.addAction(act)
        win.speed_actions[speed] = act
    win.speed_actions[1.0].setChecked(True)

    t = mb.addMenu("&Timeline")
    win.timeline_actions = {}
    for text, keys, method in TIMELINE_KEYS:
        win.timeline_actions[method] = add_action(
            win, t, text, lambda _=False, m=method: win.timeline and getattr(win.timeline, m)(), keys)
    t.addSeparator()
    add_action(win, t, "Zoom to whole shot", lambda: win.model and win.model.set_window(0, win.model.duration))

    r = mb.addMenu("&Reel")
    rc = win.reel
    win.reel_actions = [
        add_action(win, r, "Approve and next shot", rc.approve_and_next, ("Ctrl+Return", "Ctrl+Enter")),
        add_action(win, r, "Send back to review", rc.mark_needs_review, ("Ctrl+Shift+Return", "Ctrl+Shift+Enter")),
        add_action(win, r, "Next shot", lambda: rc.step_shot(1), "PgDown"),
        add_action(win, r, "Previous shot", lambda: rc.step_shot(-1), "PgUp"),
    ]
    r.addSeparator()
    for kind in ("analyse", "render"):
        text = kind.capitalize()
        win.reel_actions.append(add_action(win, r, f"{text} selected shots",
                                           lambda _=False, k=kind: rc.start_batch(k, rc.panel.selected_shots())))
        win.reel_actions.append(add_action(win, r, f"{text} all shots", lambda _=False, k=kind: rc.start_batch(k)))
    win.reel_actions.append(add_action(win, r, "Cancel the batch", rc.cancel_batch))
    for act in win.reel_actions:
        act.setEnabled(False)   # until a reel is open

    h = mb.addMenu("&Help")
    add_action(win, h, "&Keyboard shortcuts", win.show_shortcuts, "F1")
    win.act_about = add_action(win, h, "&About VDub Studio", lambda: show_about(win))

    # every action of these menus needs an open project
    win.project_actions = [a for m in (p, t, z, tm) for a in m.actions() if not a.isSeparator()]
    win.project_actions += list(win.layout_actions.values()) + list(win.overlay_actions.values())

    tb = win.addToolBar("Main")
    tb.setObjectName("toolbar_main")
    tb.setToolButtonStyle(Qt.ToolButtonStyle.ToolButtonTextBesideIcon)
    style = win.style()
    SP = style.StandardPixmap
    icons = {win.act_open: SP.SP_DialogOpenButton, win.act_save: SP.SP_DialogSaveButton,
             win.act_analyse: SP.SP_BrowserReload, win.act_export: SP.SP_ArrowForward,
             win.act_prev: SP.SP_MediaSkipBackward, win.act_play: SP.SP_MediaPlay,
             win.act_next: SP.SP_MediaSkipForward, win.act_loop: SP.SP_BrowserReload}
    for act, pixmap in icons.items():
        act.setIcon(style.standardIcon(pixmap))
    for act in (win.act_open, win.act_save, win.act_analyse, win.act_export):
        tb.addAction(act)
    tb.addSeparator()
    for act in (win.act_prev, win.act_play, win.act_next, win.act_loop):
        tb.addAction(act)
        tb.widgetForAction(act).setToolButtonStyle(Qt.ToolButtonStyle.ToolButtonIconOnly)
    tb.addSeparator()
    for mode in MODES:
        tb.addAction(win.layout_actions[mode])
        tb.widgetForAction(win.layout_actions[mode]).setToolButtonStyle(Qt.ToolButtonStyle.ToolButtonTextOnly)
    for act in tb.actions():
        set_tip_with_keys(act)
    win._rebuild_recent()
    win._set_enabled(False)


def set_tip_with_keys(act: QAction) -> None:
    """The action's tooltip: its name and its keys ("Play / pause (Space)")."""
    keys = ", ".join(k.toString(QKeySequence.SequenceFormat.NativeText) for k in act.shortcuts())
    text = act.text().replace("&", "")
    act.setToolTip(f"{text}  ({keys})" if keys else text)
