"""The main window's layout: the picture first, docks at sizes that leave it room.

An editor judges lips by eye, so the review area gets most of the window
(:data:`VIEWER_FRACTION` of its width at least) after every project open,
whatever the dock widgets of the new project would ask for. A saved layout is
restored only when the saved window still fits the screen it opens on; View >
Reset layout puts everything back.
"""

from __future__ import annotations

from PySide6.QtCore import QByteArray, QDataStream, QRect, Qt
from PySide6.QtWidgets import QTabBar

#: The least share of the window's width the viewers get after a project opens.
VIEWER_FRACTION = 0.6
#: The right dock column's share of the window width, and its bounds in pixels.
RIGHT_FRACTION, RIGHT_MIN, RIGHT_MAX = 0.24, 240, 420
#: The timeline's share of the window height, and its bounds in pixels.
BOTTOM_FRACTION, BOTTOM_MIN, BOTTOM_MAX = 0.34, 200, 380
RIGHT_DOCKS = ("Events", "Shots", "Inspector", "Pre-flight", "Metrics", "3D")
BOTTOM_DOCKS = ("Timeline", "Curves", "Jobs")


def dock_sizes(width: int, height: int) -> tuple[int, int]:
    """(right column width, timeline height) for a window of ``width`` x ``height``."""
    right = int(min(max(width * RIGHT_FRACTION, RIGHT_MIN), RIGHT_MAX, width * (1 - VIEWER_FRACTION) - 8))
    bottom = int(min(max(height * BOTTOM_FRACTION, BOTTOM_MIN), BOTTOM_MAX))
    return right, bottom


def viewer_fraction(win) -> float:
    """The share of the window's width the review area has (0 without a project)."""
    review = win.review
    if review is None or win.width() <= 0:
        return 0.0
    return review.width() / float(win.width())


def fits_screen(geometry: QRect, available: QRect, *, margin: int = 16) -> bool:
    """Whether a saved window frame lies on the available screen area (a few pixels of slack)."""
    grown = available.adjusted(-margin, -margin, margin, margin)
    return grown.contains(geometry) and geometry.width() > 200 and geometry.height() > 150


def size_docks(win) -> None:
    """Give the docks their default sizes for the window's current size.

    The right column is made wide enough for its tab names when the viewers
    keep :data:`VIEWER_FRACTION` of the width that way (a font or screen scale
    larger than the default widens the tabs).
    """
    right, bottom = dock_sizes(win.width(), win.height())
    room = int(win.width() * (1 - VIEWER_FRACTION)) - 8
    right = max(right, min(right_tabs_width(win), room))
    win.resizeDocks([win.docks[RIGHT_DOCKS[0]]], [right], Qt.Orientation.Horizontal)
    win.resizeDocks([win.docks["Timeline"]], [bottom], Qt.Orientation.Vertical)


def default_layout(win) -> None:
    """Docks where a new user expects them: tabs on the right and below, the picture in the middle."""
    for name, dock in win.docks.items():
        dock.setFloating(False)
        area = Qt.DockWidgetArea.RightDockWidgetArea if name in RIGHT_DOCKS else Qt.DockWidgetArea.BottomDockWidgetArea
        win.addDockWidget(area, dock)
    bottom = [n for n in BOTTOM_DOCKS if n in win.docks]
    for name in bottom[1:]:
        win.tabifyDockWidget(win.docks[bottom[0]], win.docks[name])
    for name in RIGHT_DOCKS[1:]:
        win.tabifyDockWidget(win.docks[RIGHT_DOCKS[0]], win.docks[name])
    for name, dock in win.docks.items():
        dock.setVisible(name != "Shots" or win.reel.reel is not None)   # no reel: no shot list to show
    win.docks["Timeline"].raise_()
    win.docks[RIGHT_DOCKS[0]].raise_()   # the review queue first: parameters are touched rarely
    if win.reel.reel is not None:
        win.docks["Shots"].raise_()      # a reel is open: its shot list is the queue
    tidy_dock_tabs(win)
    size_docks(win)


def dock_tab_bars(win) -> list[QTabBar]:
    """The tab bars of the window's tabified docks (not the tab widgets inside panels)."""
    return [bar for bar in win.findChildren(QTabBar) if bar.parent() is win]


def right_tabs_width(win) -> int:
    """Pixels the right column's dock tabs need to show every name whole (0: no tabs yet)."""
    names = {win.docks[n].windowTitle() for n in RIGHT_DOCKS if n in win.docks}
    widths = [sum(bar.tabSizeHint(i).width() for i in range(bar.count())) + 8
              for bar in dock_tab_bars(win)   # Qt keeps unused bars around: the ones that hold these docks
              if bar.count() > 1 and all(bar.tabText(i) in names for i in range(bar.count()))]
    return max(widths, default=0)


def fit_right_tabs(win) -> None:
    """Widen the right column to show its tab names whole (after a dock joined it), never below the viewers' share."""
    tidy_dock_tabs(win)
    dock = win.docks[RIGHT_DOCKS[0]]
    need = min(right_tabs_width(win), int(win.width() * (1 - VIEWER_FRACTION)) - 8)
    if dock.isVisible() and not dock.isFloating() and dock.width() < need:
        win.resizeDocks([dock], [need], Qt.Orientation.Horizontal)


def tidy_dock_tabs(win) -> None:
    """Dock tabs show their whole names ("Pre-flight", not "Pre-fli...").

    Qt elides the tabs of tabified docks to fit the column; a panel whose name
    is cut to three letters is hard to find. Full names, with scroll arrows
    when the column is too narrow for all of them.
    """
    for bar in dock_tab_bars(win):
        bar.setElideMode(Qt.TextElideMode.ElideNone)
        bar.setUsesScrollButtons(True)
        bar.setExpanding(False)


def ensure_viewer_room(win) -> None:
    """After a project opened: shrink the docks when the viewers got less than :data:`VIEWER_FRACTION`."""
    if win.review is None:
        return
    layout = win.layout()
    if layout is not None:
        layout.activate()
    if viewer_fraction(win) < VIEWER_FRACTION:
        size_docks(win)
        if layout is not None:
            layout.activate()


def saved_frame(geometry: bytes) -> tuple[QRect, bool] | None:
    """The window frame and the maximised flag recorded in ``QWidget.saveGeometry`` bytes (None: unreadable).

    Read before restoring: ``restoreGeometry`` itself shrinks a frame that is
    too large for the screen, which would hide that the layout was made for
    another monitor.
    """
    stream = QDataStream(QByteArray(geometry))
    stream.setByteOrder(QDataStream.ByteOrder.BigEndian)
    magic = stream.readUInt32()
    if magic != 0x1D9D0CB:
        return None
    stream.readUInt16()
    stream.readUInt16()
    frame = QRect()
    stream >> frame
    normal = QRect()
    stream >> normal
    stream.readInt32()   # screen number
    maximised = stream.readUInt8() != 0
    return frame, maximised


def restore_saved(win, geometry: bytes, state: bytes) -> bool:
    """Restore a saved window geometry and dock state when the window still fits its screen."""
    if not geometry:
        return False
    saved = saved_frame(geometry)
    screen = win.screen()
    if saved is None or screen is None:
        return False
    frame, maximised = saved
    if not maximised and not fits_screen(frame, screen.availableGeometry()):
        fit_to_screen(win)
        return False
    if not win.restoreGeometry(QByteArray(geometry)):
        return False
    if state:
        win.restoreState(QByteArray(state))
    return True


def fit_to_screen(win) -> None:
    """Shrink the window to the screen's available area when it is larger."""
    screen = win.screen()
    if screen is None:
        return
    avail = screen.availableGeometry()
    w, h = min(win.width(), avail.width()), min(win.height(), avail.height())
    if (w, h) != (win.width(), win.height()):
        win.resize(w, h)
        win.move(avail.topLeft())
