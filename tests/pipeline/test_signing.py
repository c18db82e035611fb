"""Signing credentials: the local certificate is made once, a configured one is checked before use."""

from __future__ import annotations

import stat

import pytest

from vdub_studio.pipeline import signing


@pytest.fixture
def config(tmp_path, monkeypatch):
    monkeypatch.setenv(signing.ENV_CONFIG, str(tmp_path / "cfg"))
    monkeypatch.delenv(signing.ENV_CERT, raising=False)
    monkeypatch.delenv(signing.ENV_KEY, raising=False)
    return tmp_path / "cfg" / "signing"


def test_local_certificate_is_made_once_and_says_unverified(config):
    assert signing.signing_state()[1].startswith("signed with a local certificate VDub Studio makes")
    with pytest.raises(signing.SigningError, match="no local signing certificate"):
        signing.credentials(create=False)
    first = signing.credentials()
    assert first.local and first.alg == "ES256" and "unverified" in first.describe()
    assert stat.S_IMODE((config / signing.LOCAL_KEY).stat().st_mode) == 0o600
    again = signing.credentials()
    assert again.chain == first.chain and again.key == first.key  # made once, then reused
    assert sorted(p.name for p in config.parent.iterdir()) == ["signing"]  # no temporary folder left
    from cryptography import x509

    leaf, root = x509.load_pem_x509_certificates(first.chain)
    assert leaf.issuer == root.subject and leaf.issuer != leaf.subject  # not a self-signed end entity
    assert "unverified" in leaf.subject.rfc4514_string()


def test_configured_files_are_checked(config, tmp_path, monkeypatch):
    monkeypatch.setenv(signing.ENV_CERT, str(tmp_path / "nope.pem"))
    with pytest.raises(signing.SigningError, match="set both"):
        signing.credentials()
    monkeypatch.setenv(signing.ENV_KEY, str(tmp_path / "nope.key"))
    with pytest.raises(signing.SigningError, match="does not exist"):
        signing.credentials()
    (tmp_path / "nope.pem").write_text("not a certificate")
    (tmp_path / "nope.key").write_text("not a key")
    with pytest.raises(signing.SigningError, match="not a PEM certificate chain"):
        signing.credentials()
    usable, sentence = signing.signing_state()
    assert not usable and "not a PEM certificate chain" in sentence
