"""Words for people: plain labels, units and tips for every parameter and figure; readable problems."""

from __future__ import annotations

import re
from dataclasses import fields

from PySide6.QtWidgets import QFormLayout, QLabel

from vdub_studio.core.project import MethodParams
from vdub_studio.gui.labels import METRICS, PARAMS
from vdub_studio.gui.metrics import ATTENTION, PASS, MetricsPanel

from windows import close_window, fake_window, media_project

CODE_WORDS = re.compile(r"\w_\w|Eq\.|paper|english_dub")


def test_every_parameter_has_words_and_no_code_names(qtbot, tmp_path):
    assert {f.name for f in fields(MethodParams)} <= set(PARAMS)    # a new parameter needs its words
    win = fake_window(qtbot)
    assert win.open_project(media_project(tmp_path, "a.vdub"), recover=False)
    form = win.inspector.findChild(QFormLayout)
    shown = 0
    for name, w in win.inspector.widgets.items():
        label = form.labelForField(w)
        assert isinstance(label, QLabel) and label.text() and not CODE_WORDS.search(label.text()), label.text()
        assert w.toolTip() and not CODE_WORDS.search(w.toolTip()), (name, w.toolTip())
        shown += 1
    assert shown == len(fields(MethodParams))
    assert form.labelForField(win.inspector.widgets["feather_radius"]).text() == "Blend edge softness (px)"
    box = win.inspector.widgets["seam_color_match"]
    assert not any(CODE_WORDS.search(box.itemText(i)) for i in range(box.count()))
    close_window(win)


def test_metrics_show_words_aims_and_pass_or_attention(qtbot):
    panel = MetricsPanel()
    qtbot.addWidget(panel)
    figures = {"bilabial_events": 9, "closure_hit_rate": 1.0, "closure_hit_rate_untouched": 0.444,
               "open_corr": 0.62, "silence_motion": 0.008, "outside_mask_identical": True,
               "region_below_eyes": True, "flicker_ratio": 1.9, "retracked_valid_fraction": 1.0,
               "changed_frames": 200, "frames": 200}
    panel.show_metrics(figures)
    rows = {panel.table.item(i, 0).text(): i for i in range(panel.table.rowCount())}
    assert all(not CODE_WORDS.search(k) for k in rows)
    hit = rows["Closures that close"]
    assert panel.table.item(hit, 2).text() == "at least 0.90  (met)"
    assert panel.table.item(hit, 1).foreground().color() == PASS
    flicker = rows["Mouth flicker against the original"]
    assert panel.table.item(flicker, 1).foreground().color() == ATTENTION
    assert "needs attention" in panel.table.item(flicker, 2).text()
    assert panel.verdicts["open_corr"] == "attention" and panel.verdicts["outside_mask_identical"] == "pass"
    assert panel.table.item(rows["Picture untouched outside the mouth"], 1).text() == "yes"
    assert "2 need attention" in panel.note.text()
    assert all(m.tip and not CODE_WORDS.search(m.label) for m in METRICS.values())


def test_a_bad_textgrid_is_said_in_a_sentence(qtbot, tmp_path):
    win = fake_window(qtbot)
    assert win.open_project(media_project(tmp_path, "a.vdub"), recover=False)
    bad = tmp_path / "broken.TextGrid"
    bad.write_text('File type = "ooTextFile"\nObject class = "TextGrid"\n\nxmin = 0\n')
    events = list(win.session.project.events)
    assert not win.import_textgrid(bad)
    msg = win.errors[-1]
    assert msg.startswith("broken.TextGrid could not be read as a TextGrid") and "Nothing was changed" in msg
    assert "index" not in msg and "(" not in msg
    assert list(win.session.project.events) == list(events)
    close_window(win)


def test_a_textgrid_of_words_only_keeps_the_events(qtbot, tmp_path):
    from vdub_studio.core.commands import AddEventCommand
    from vdub_studio.core.events import LipEvent
    from vdub_studio.speech.align import Segment
    from vdub_studio.speech.textgrid import write_textgrid

    win = fake_window(qtbot)
    assert win.open_project(media_project(tmp_path, "a.vdub"), recover=False)
    win.controller.push(AddEventCommand(LipEvent(0.6, 0.8, id="a")))
    tg = tmp_path / "aligned.TextGrid"
    write_textgrid(tg, words=[Segment(0.2, 0.9, "place")], phones=[Segment(0.2, 0.3, "P")], events=[], duration=3.0)
    steps = win.controller.stack.count()
    assert win.import_textgrid(tg)
    assert [e.id for e in win.session.project.events] == ["a"] and win.controller.stack.count() == steps
    assert [w[2] for w in win.timeline.words] == ["place"]
    close_window(win)
