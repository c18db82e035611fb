"""Content credentials on real exports of the GRID pair: read back with c2pa.Reader, tampered, configured.

One dub (MP4 + review) and two renders (MOV, PNG sequence) of the same
project; every test reads what those real exports carry.
"""

from __future__ import annotations

import datetime as dt
import io
import json
import shutil
import subprocess
import sys

import c2pa
import pytest

from tests.conftest import require
from vdub_studio.cli.main import main
from vdub_studio.core.project import Project, file_sha256
from vdub_studio.media import probe
from vdub_studio.pipeline.provenance import (COMPOSITE_TRAINED, CONSENT_LABEL, SEQUENCE_INDEX, SEQUENCE_SIDECAR,
                                             read_provenance)

pytestmark = pytest.mark.integration


@pytest.fixture(scope="module")
def exports(testdata, tmp_path_factory):
    target = require(testdata / "video" / "grid_bbaf2n.mpg")
    dubber = require(testdata / "video" / "grid_pwij3p.mpg")
    d = tmp_path_factory.mktemp("prov")
    out, review = d / "dub.mp4", d / "review.mp4"
    assert main(["dub", str(target), str(dubber), "-o", str(out), "--review", str(review), "--quiet"]) == 0
    project = d / "dub.vdub"
    assert main(["consent", str(project), "--add", "--performer", "GRID speaker s1 (role: reader)",
                 "--agreement", "GRID corpus licence, CC BY 4.0", "--recorded-by", "test suite",
                 "--date", "2026-12-18"]) == 0
    mov, seq = d / "dub.mov", d / "seq"
    assert main(["render", str(project), "-o", str(mov), "--range", "10:30", "--quiet"]) == 0
    assert main(["render", str(project), "-o", str(seq), "--format", "png", "--range", "5:15", "--quiet"]) == 0
    return {"target": target, "dubber": dubber, "mp4": out, "review": review, "mov": mov, "seq": seq,
            "project": project}


def _active(path):
    with c2pa.Reader(str(path)) as reader:
        store = json.loads(reader.json())
        return store["manifests"][store["active_manifest"]], reader.get_validation_state(), \
            reader.get_validation_results()


def _actions(manifest):
    return [a for x in manifest["assertions"] if x["label"].startswith("c2pa.actions") for a in x["data"]["actions"]]


def _assertion(manifest, label):
    return next(x["data"] for x in manifest["assertions"] if x["label"] == label)


@pytest.mark.parametrize("kind, frames", [("mp4", (0, 74)), ("mov", (10, 29))])
def test_export_carries_source_type_actions_ingredient_hashes(exports, kind, frames):
    manifest, state, results = _active(exports[kind])
    assert state == "Valid"  # signature and binding intact; the local signer is on no trust list
    assert [f["code"] for f in results["activeManifest"]["failure"]] == ["signingCredential.untrusted"]
    assert manifest["claim_generator_info"][0]["name"] == "VDub Studio"
    edited = [a for a in _actions(manifest) if a["action"] == "c2pa.edited"]
    assert len(edited) == 1 and edited[0]["digitalSourceType"] == COMPOSITE_TRAINED
    assert edited[0]["softwareAgent"]["name"] == "VDub Studio"
    # frames and region: one run over the tracked frames of the rendered range, a box inside the picture
    (change,) = edited[0]["changes"]
    fr = next(r["frame"] for r in change["region"] if r["type"] == "frame")
    assert (fr["start"], fr["end"]) == frames
    shape = next(r["shape"] for r in change["region"] if r["type"] == "spatial")
    w, h = probe(exports["target"]).display_size
    assert 0 <= shape["origin"]["x"] and shape["origin"]["x"] + shape["width"] <= w
    assert h * 0.4 < shape["origin"]["y"] < h and 20 < shape["width"] < w / 2
    hashes = {i["title"]: i["metadata"]["com.vdub-studio.sha256"] for i in manifest["ingredients"]}
    assert hashes == {exports["target"].name: file_sha256(exports["target"]),
                      exports["dubber"].name: file_sha256(exports["dubber"])}
    assert {i["title"]: i["relationship"] for i in manifest["ingredients"]}[exports["target"].name] == "parentOf"


def test_consent_is_in_the_manifest_once_recorded(exports):
    before, _, _ = _active(exports["mp4"])  # the dub ran before the consent was recorded
    assert _assertion(before, CONSENT_LABEL)["records"] == []
    assert "no consent record" in _assertion(before, CONSENT_LABEL)["missing"]
    after, _, _ = _active(exports["mov"])
    (rec,) = _assertion(after, CONSENT_LABEL)["records"]
    assert rec == Project.load(exports["project"]).consent[0].to_dict()
    assert rec["agreement"] == "GRID corpus licence, CC BY 4.0" and "missing" not in _assertion(after, CONSENT_LABEL)


def test_review_region_is_the_result_panel(exports):
    manifest, _, _ = _active(exports["review"])
    edited = [a for a in _actions(manifest) if a["action"] == "c2pa.edited" and "changes" in a]
    shape = next(r["shape"] for r in edited[0]["changes"][0]["region"] if r["type"] == "spatial")
    w = probe(exports["target"]).display_size[0]
    review_w = probe(exports["review"]).display_size[0]
    assert review_w - w <= shape["origin"]["x"] < review_w


def _flip_media_byte(path):
    """Flip one byte in the middle of the mdat box (the coded pictures) of an MP4/MOV."""
    data = bytearray(path.read_bytes())
    i = data.find(b"mdat")
    assert i > 0
    size = int.from_bytes(data[i - 4:i], "big")
    k = i + 4 + (size - 8) // 2
    data[k] ^= 0xFF
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("kind", ["mp4", "mov"])
def test_one_changed_byte_of_the_video_is_detected(exports, tmp_path, kind):
    copy = tmp_path / exports[kind].name
    shutil.copy(exports[kind], copy)
    assert read_provenance(copy).intact
    _flip_media_byte(copy)
    report = read_provenance(copy)
    assert not report.intact and report.state == "Invalid"
    assert "assertion.bmffHash.mismatch" in {f["code"] for f in report.failures}
    r = subprocess.run([sys.executable, "-m", "vdub_studio", "provenance", str(copy)], capture_output=True, text=True)
    assert r.returncode == 1 and "NOT INTACT" in r.stdout


def test_png_sequence_sidecar_validates_and_catches_a_changed_frame(exports, tmp_path):
    seq = exports["seq"]
    assert (seq / SEQUENCE_SIDECAR).is_file() and (seq / SEQUENCE_INDEX).is_file()
    index = (seq / SEQUENCE_INDEX).read_bytes()
    with c2pa.Reader("application/octet-stream", io.BytesIO(index), (seq / SEQUENCE_SIDECAR).read_bytes()) as r:
        assert r.get_validation_state() == "Valid"
        store = json.loads(r.json())
    manifest = store["manifests"][store["active_manifest"]]
    edited = [a for a in _actions(manifest) if a["action"] == "c2pa.edited"]
    assert edited[0]["digitalSourceType"] == COMPOSITE_TRAINED
    listed = [f["name"] for f in json.loads(index)["files"]]
    assert listed == sorted(p.name for p in seq.iterdir() if p.name not in (SEQUENCE_INDEX, SEQUENCE_SIDECAR))
    assert len([n for n in listed if n.endswith(".png")]) == 10 and "audio.wav" in listed
    assert read_provenance(seq).intact

    copy = tmp_path / "seq"
    shutil.copytree(seq, copy)
    frame = copy / "frame_000003.png"
    data = bytearray(frame.read_bytes())
    data[len(data) // 2] ^= 0x01
    frame.write_bytes(bytes(data))
    report = read_provenance(copy)
    assert not report.intact and report.sequence_problems == ["frame_000003.png was changed after the export"]
    # an index edited to match the changed frame breaks the C2PA hard binding instead
    doc = json.loads((copy / SEQUENCE_INDEX).read_text())
    next(f for f in doc["files"] if f["name"] == frame.name)["sha256"] = file_sha256(frame)
    (copy / SEQUENCE_INDEX).write_text(json.dumps(doc, indent=1) + "\n")
    report = read_provenance(copy)
    assert not report.intact and report.state == "Invalid" and not report.sequence_problems


def test_no_provenance_flag_writes_an_unsigned_file_and_says_so(exports, tmp_path):
    out = tmp_path / "plain.mp4"
    r = subprocess.run([sys.executable, "-m", "vdub_studio", "render", str(exports["project"]), "-o", str(out),
                        "--range", "0:5", "--no-provenance", "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0 and "NO content credentials" in r.stderr
    r = subprocess.run([sys.executable, "-m", "vdub_studio", "provenance", str(out)], capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "carries no content credentials" in r.stderr


def _user_certificate(folder, cn="Dubbing House QA signer"):
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = dt.datetime.now(dt.timezone.utc)
    ca_key, key = ec.generate_private_key(ec.SECP384R1()), ec.generate_private_key(ec.SECP384R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "Dubbing House CA")])
    ku = dict(content_commitment=False, key_encipherment=False, data_encipherment=False, key_agreement=False,
              encipher_only=False, decipher_only=False)
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
          .serial_number(1).not_valid_before(now - dt.timedelta(days=1)).not_valid_after(now + dt.timedelta(days=30))
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=False, key_cert_sign=True, crl_sign=True, **ku), critical=True)
          .sign(ca_key, hashes.SHA384()))
    leaf = (x509.CertificateBuilder().subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn)]))
            .issuer_name(ca_name).public_key(key.public_key()).serial_number(2)
            .not_valid_before(now - dt.timedelta(days=1)).not_valid_after(now + dt.timedelta(days=30))
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=False, crl_sign=False, **ku),
                           critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.EMAIL_PROTECTION]), critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False)
            .sign(ca_key, hashes.SHA384()))
    pem = serialization.Encoding.PEM
    (folder / "chain.pem").write_bytes(leaf.public_bytes(pem) + ca.public_bytes(pem))
    (folder / "key.pem").write_bytes(key.private_bytes(pem, serialization.PrivateFormat.PKCS8,
                                                       serialization.NoEncryption()))
    return folder / "chain.pem", folder / "key.pem"


def test_configured_certificate_signs_and_a_bad_one_stops_before_any_work(exports, tmp_path, monkeypatch):
    chain, key = _user_certificate(tmp_path)
    monkeypatch.setenv("VDUB_SIGNING_CERT", str(chain))
    monkeypatch.setenv("VDUB_SIGNING_KEY", str(key))
    out = tmp_path / "signed.mp4"
    r = subprocess.run([sys.executable, "-m", "vdub_studio", "render", str(exports["project"]), "-o", str(out),
                        "--range", "0:5", "--quiet"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "signed by Dubbing House QA signer" in r.stdout
    manifest, state, _ = _active(out)
    assert state == "Valid" and manifest["signature_info"]["common_name"] == "Dubbing House QA signer"
    assert manifest["signature_info"]["alg"].upper() == "ES384"
    assert _assertion(manifest, "com.vdub-studio.signing")["certificate"] == "configured by the user"

    (tmp_path / "other").mkdir()
    other = _user_certificate(tmp_path / "other")[1]
    monkeypatch.setenv("VDUB_SIGNING_KEY", str(other))  # a key that is not the certificate's
    before = sorted(p.name for p in tmp_path.iterdir())
    bad = tmp_path / "bad.mp4"
    r = subprocess.run([sys.executable, "-m", "vdub_studio", "render", str(exports["project"]), "-o", str(bad),
                        "--range", "0:5", "--quiet"], capture_output=True, text=True)
    assert r.returncode == 2 and "does not belong to the first certificate" in r.stderr
    assert r.stderr.count("\n") == 1 and sorted(p.name for p in tmp_path.iterdir()) == before


def test_provenance_reads_another_tools_manifest(tmp_path):
    """A PNG signed by some other tool (made here with c2pa directly) prints its own generator and actions."""
    import zlib

    from vdub_studio.pipeline.signing import credentials

    pixels = b"".join(b"\x00" + b"".join(bytes([x * 8, y * 8, 128]) for x in range(32)) for y in range(32))

    def chunk(kind, body):
        return len(body).to_bytes(4, "big") + kind + body + zlib.crc32(kind + body).to_bytes(4, "big")

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", (32).to_bytes(4, "big") * 2 + b"\x08\x02\x00\x00\x00")
           + chunk(b"IDAT", zlib.compress(pixels)) + chunk(b"IEND", b""))
    src, dst = tmp_path / "plain.png", tmp_path / "other.png"
    src.write_bytes(png)
    creds = credentials()
    signer = c2pa.Signer.from_info(c2pa.C2paSignerInfo(c2pa.C2paSigningAlg.ES256, creds.chain, creds.key, None))
    builder = c2pa.Builder({"claim_generator_info": [{"name": "Other Editor", "version": "9.1"}], "title": "other.png",
                            "assertions": [{"label": "c2pa.actions.v2", "data": {"actions": [
                                {"action": "c2pa.created", "digitalSourceType":
                                 "http://cv.iptc.org/newscodes/digitalsourcetype/digitalCreation"}]}}]})
    with open(src, "rb") as s, open(dst, "w+b") as d:
        builder.sign(signer, "image/png", s, d)
    r = subprocess.run([sys.executable, "-m", "vdub_studio", "provenance", str(dst)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "made with: Other Editor 9.1" in r.stdout and "action: c2pa.created [digitalCreation]" in r.stdout
