"""The editor's consent records dialog, the pre-flight consent row and the export dialog's provenance state."""

from __future__ import annotations

from PySide6.QtCore import Qt
from PySide6.QtWidgets import QPushButton, QTableWidgetItem

from vdub_studio.core.consent import ConsentRecord
from vdub_studio.gui.consent_dialog import ConsentDialog
from vdub_studio.gui.export_dialog import ExportDialog

from test_main_window import project_dir, window  # noqa: F401  (fixtures)

RECORD = ConsentRecord("Jane Doe (role: Anna)", "CT-2026-0142", "M. Editor", "2026-12-18T07:45:00Z")


def test_dialog_adds_a_record_and_refuses_an_incomplete_one(qtbot):
    dlg = ConsentDialog([RECORD], recorder="editor1")
    qtbot.addWidget(dlg)
    assert dlg.records() == (RECORD,)
    buttons = {b.text(): b for b in dlg.findChildren(QPushButton)}
    qtbot.mouseClick(buttons["Add"], Qt.MouseButton.LeftButton)
    assert dlg.table.rowCount() == 2
    assert dlg.table.item(1, 2).text() == "editor1" and dlg.table.item(1, 3).text().endswith("Z")
    dlg.accept()  # the new row has no performer: the dialog stays open and says so
    assert dlg.result() == 0 and "row 2: performer is empty" in dlg.error.text()
    dlg.table.setItem(1, 0, QTableWidgetItem("Actor 2"))
    dlg.table.setItem(1, 1, QTableWidgetItem("CT-2026-0150"))
    dlg.accept()
    assert dlg.result() == 1
    assert [r.performer for r in dlg.records()] == ["Jane Doe (role: Anna)", "Actor 2"]


def test_consent_edit_is_one_undo_step_and_updates_preflight(qtbot, window, monkeypatch):
    win = window
    rows = {c.name: c for c in win.preflight.checks}
    assert rows["consent records"].level == "warn"
    monkeypatch.setattr(ConsentDialog, "exec", lambda self: (self._append(RECORD.to_dict()), 1)[1])
    count = win.controller.stack.count()
    win.act_consent.trigger()
    assert win.session.project.consent == (RECORD,)
    assert win.controller.stack.count() == count + 1 and win.isWindowModified()
    rows = {c.name: c for c in win.preflight.checks}
    assert rows["consent records"].level == "ok" and "Jane Doe" in rows["consent records"].value
    win.controller.stack.undo()
    assert win.session.project.consent == ()


def test_export_dialog_shows_signing_and_unsigned_takes_a_tick(qtbot, window, tmp_path):
    dlg = ExportDialog(tmp_path, "shot")
    qtbot.addWidget(dlg)
    assert dlg.signing.text().startswith("Content credentials: signed with")
    assert "unverified" in dlg.signing.text() and dlg.provenance()
    dlg.select("curves_csv")
    assert dlg.signing.isHidden()
    dlg.select("mp4", tmp_path / "out.mp4")
    assert not dlg.signing.isHidden()
    dlg.unsigned.setChecked(True)
    assert not dlg.provenance()
    win = window
    job = win.start_export(*dlg.chosen(), provenance=dlg.provenance())
    qtbot.waitUntil(lambda: job.state != "running", timeout=5000)
    assert job.state == "done" and win.sessions[-1].provenance == [False]


def test_export_dialog_says_when_the_configured_certificate_cannot_sign(qtbot, tmp_path, monkeypatch):
    monkeypatch.setenv("VDUB_SIGNING_CERT", str(tmp_path / "missing.pem"))
    monkeypatch.setenv("VDUB_SIGNING_KEY", str(tmp_path / "missing.key"))
    dlg = ExportDialog(tmp_path, "shot")
    qtbot.addWidget(dlg)
    assert dlg.signing.text().startswith("Cannot sign: the signing certificate") and not dlg.signing_usable


def test_about_dialog_shows_the_version_commit_and_model_hashes(qtbot):
    from vdub_studio.capture.models import MODEL_SHA256
    from vdub_studio.gui.about_dialog import AboutDialog
    from vdub_studio.pipeline.about import version_text

    dlg = AboutDialog()
    qtbot.addWidget(dlg)
    text = dlg.text.text()
    assert text == version_text() and text.startswith("vdub-studio 0.")
    assert MODEL_SHA256 in text and "commit: " in text and "speech model: pocketsphinx en-us sha256 " in text
