"""Who signs the content credentials: the user's certificate, or a local one made once.

The signing certificate is the user's choice (``docs/provenance.md``):

1. ``VDUB_SIGNING_CERT`` and ``VDUB_SIGNING_KEY``: PEM files of a certificate
   chain (the signer first) and its private key, for example from the
   dubbing house's C2PA certificate authority. Optional ``VDUB_SIGNING_TSA``:
   an RFC 3161 time-stamp server.
2. Otherwise a local certificate, created once in the user's configuration
   folder (``platformdirs.user_config_dir("vdub-studio")/signing``, or
   ``$VDUB_CONFIG_DIR/signing``) with the ``cryptography`` package: a local
   root and a signer it issued (C2PA validators refuse a self-signed
   end-entity certificate outright, so the root is separate). Its
   organisation says "unverified", so every reader sees that no one vouches
   for it; the manifest says so too.

The algorithm follows the key: EC P-256/P-384/P-521 give ES256/ES384/ES512,
Ed25519 gives Ed25519, RSA gives PS256.
"""

from __future__ import annotations

import datetime as _dt
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec, ed25519, rsa
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID
from platformdirs import user_config_dir

from vdub_studio.core.errors import VdubError

ENV_CERT = "VDUB_SIGNING_CERT"
ENV_KEY = "VDUB_SIGNING_KEY"
ENV_TSA = "VDUB_SIGNING_TSA"
ENV_CONFIG = "VDUB_CONFIG_DIR"
#: Organisation of the local certificate: what a reader of the manifest sees as the issuer.
LOCAL_ORGANISATION = "VDub Studio local certificate (unverified)"
LOCAL_CHAIN, LOCAL_KEY = "chain.pem", "key.pem"
#: Validity of the local certificate, in days.
LOCAL_DAYS = 3650


class SigningError(VdubError):
    """The configured certificate or key cannot be used to sign."""


@dataclass(frozen=True)
class Credentials:
    """A certificate chain and key ready for C2PA signing.

    Parameters
    ----------
    chain : bytes
        PEM certificates, the signer first.
    key : bytes
        PEM private key of the signer.
    alg : str
        C2PA signing algorithm name (``ES256``, ``PS256``, ``ED25519``, ...).
    local : bool
        The local certificate made by VDub Studio (no one vouches for it).
    subject : str
        Common name of the signer, for messages.
    source : str
        Where it came from (a path), for messages.
    tsa_url : str, optional
        RFC 3161 time-stamp server.
    """

    chain: bytes
    key: bytes
    alg: str
    local: bool
    subject: str
    source: str
    tsa_url: str | None = None

    def describe(self) -> str:
        """One sentence for the user: who signs, and whether anyone vouches for it."""
        if self.local:
            return (f"signed with VDub Studio's local certificate ({self.source}): unverified, no one vouches for it; "
                    f"set {ENV_CERT} and {ENV_KEY} to sign with your organisation's certificate")
        return f"signed by {self.subject} (certificate {self.source})"


def config_dir() -> Path:
    """The user's VDub Studio configuration folder (``$VDUB_CONFIG_DIR`` when set)."""
    env = os.environ.get(ENV_CONFIG)
    if env:
        return Path(env)
    return Path(user_config_dir("vdub-studio", appauthor=False))


def local_certificate_dir() -> Path:
    """Where the local signing certificate lives."""
    return config_dir() / "signing"


def credentials(*, create: bool = True) -> Credentials:
    """The credentials an export is signed with now (see the module docstring).

    Parameters
    ----------
    create : bool
        Make the local certificate when it does not exist yet (else ``SigningError``).

    Raises
    ------
    SigningError
        If a configured file is missing, unreadable, not PEM, or the key does
        not belong to the certificate.
    """
    cert_env, key_env = os.environ.get(ENV_CERT), os.environ.get(ENV_KEY)
    if cert_env or key_env:
        if not (cert_env and key_env):
            raise SigningError(f"set both {ENV_CERT} and {ENV_KEY} (the certificate chain and its private key), "
                               "or neither to use the local certificate")
        chain, key = _read(Path(cert_env), "signing certificate"), _read(Path(key_env), "signing key")
        return _checked(chain, key, local=False, source=cert_env, tsa_url=os.environ.get(ENV_TSA) or None)
    folder = local_certificate_dir()
    if not (folder / LOCAL_CHAIN).is_file() or not (folder / LOCAL_KEY).is_file():
        if not create:
            raise SigningError(f"no local signing certificate in {folder} yet")
        _create_local(folder)
    chain, key = _read(folder / LOCAL_CHAIN, "local certificate"), _read(folder / LOCAL_KEY, "local key")
    return _checked(chain, key, local=True, source=str(folder), tsa_url=os.environ.get(ENV_TSA) or None)


def _read(path: Path, what: str) -> bytes:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        raise SigningError(f"the {what} {path} does not exist") from None
    except IsADirectoryError:
        raise SigningError(f"the {what} {path} is a folder, not a PEM file") from None
    except OSError as exc:
        raise SigningError(f"cannot read the {what} {path}: {exc.strerror or exc}") from None


def _checked(chain: bytes, key: bytes, *, local: bool, source: str, tsa_url: str | None) -> Credentials:
    """Parse and cross-check a chain and key; pick the algorithm from the key."""
    try:
        certs = x509.load_pem_x509_certificates(chain)
    except ValueError:
        raise SigningError(f"the signing certificate {source} is not a PEM certificate chain") from None
    try:
        private = serialization.load_pem_private_key(key, password=None)
    except (ValueError, TypeError) as exc:
        raise SigningError(f"the signing key for {source} is not an unencrypted PEM private key ({exc})") from None
    pub = certs[0].public_key()
    if pub.public_bytes(serialization.Encoding.DER, serialization.PublicFormat.SubjectPublicKeyInfo) != \
            private.public_key().public_bytes(serialization.Encoding.DER,
                                              serialization.PublicFormat.SubjectPublicKeyInfo):
        raise SigningError(f"the signing key does not belong to the first certificate of {source}")
    if isinstance(private, ec.EllipticCurvePrivateKey):
        alg = {"secp256r1": "ES256", "secp384r1": "ES384", "secp521r1": "ES512"}.get(private.curve.name)
    elif isinstance(private, ed25519.Ed25519PrivateKey):
        alg = "ED25519"
    elif isinstance(private, rsa.RSAPrivateKey):
        alg = "PS256"
    else:
        alg = None
    if alg is None:
        raise SigningError(f"the signing key of {source} is of a kind C2PA does not sign with "
                           "(use EC P-256/P-384/P-521, Ed25519 or RSA)")
    now = _dt.datetime.now(_dt.timezone.utc)
    if not certs[0].not_valid_before_utc <= now <= certs[0].not_valid_after_utc:
        raise SigningError(f"the signing certificate {source} is not valid now (valid "
                           f"{certs[0].not_valid_before_utc:%Y-%m-%d} to {certs[0].not_valid_after_utc:%Y-%m-%d})")
    cn = certs[0].subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    subject = str(cn[0].value) if cn else certs[0].subject.rfc4514_string()
    return Credentials(chain, key, alg, local, subject, source, tsa_url)


def _create_local(folder: Path) -> None:
    """Make the local root and signer in ``folder`` (atomically: a concurrent run's copy wins)."""
    def name(cn: str) -> x509.Name:
        return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, cn),
                          x509.NameAttribute(NameOID.ORGANIZATION_NAME, LOCAL_ORGANISATION)])

    def usage(*, sign: bool) -> x509.KeyUsage:
        return x509.KeyUsage(digital_signature=not sign, content_commitment=False, key_encipherment=False,
                             data_encipherment=False, key_agreement=False, key_cert_sign=sign, crl_sign=sign,
                             encipher_only=False, decipher_only=False)

    now = _dt.datetime.now(_dt.timezone.utc)
    begin, end = now - _dt.timedelta(days=1), now + _dt.timedelta(days=LOCAL_DAYS)
    root_key, key = ec.generate_private_key(ec.SECP256R1()), ec.generate_private_key(ec.SECP256R1())
    who = os.environ.get("USER") or "this user"
    root_name, signer_name = name(f"VDub Studio local root ({who})"), name(f"VDub Studio local signer ({who})")
    root = (x509.CertificateBuilder().subject_name(root_name).issuer_name(root_name)
            .public_key(root_key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(begin).not_valid_after(end)
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(usage(sign=True), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(root_key.public_key()), critical=False)
            .sign(root_key, hashes.SHA256()))
    leaf = (x509.CertificateBuilder().subject_name(signer_name).issuer_name(root_name)
            .public_key(key.public_key()).serial_number(x509.random_serial_number())
            .not_valid_before(begin).not_valid_after(end)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(usage(sign=False), critical=True)
            .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.EMAIL_PROTECTION]), critical=False)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(root_key.public_key()), critical=False)
            .sign(root_key, hashes.SHA256()))
    pem = serialization.Encoding.PEM
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".signing.", dir=folder.parent))
    except OSError as exc:
        raise SigningError(f"cannot create the local signing certificate in {folder}: {exc.strerror or exc}") from None
    try:
        (tmp / LOCAL_CHAIN).write_bytes(leaf.public_bytes(pem) + root.public_bytes(pem))
        fd = os.open(tmp / LOCAL_KEY, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(fd, "wb") as fh:
            fh.write(key.private_bytes(pem, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()))
        try:
            os.rename(tmp, folder)  # fails if a concurrent run (or the user) made the folder meanwhile
        except OSError:
            if not ((folder / LOCAL_CHAIN).is_file() and (folder / LOCAL_KEY).is_file()):
                raise SigningError(f"cannot create the local signing certificate: {folder} exists but holds no "
                                   f"{LOCAL_CHAIN} and {LOCAL_KEY}; move it away") from None
    except OSError as exc:
        raise SigningError(f"cannot create the local signing certificate in {folder}: {exc.strerror or exc}") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def signing_state() -> tuple[bool, str]:
    """What an export would say about its signature now, without making anything: ``(usable, sentence)``.

    For the editor's export dialog; ``usable`` is False when a configured
    certificate cannot sign (the sentence says why).
    """
    if os.environ.get(ENV_CERT) or os.environ.get(ENV_KEY):
        try:
            return True, credentials(create=False).describe()
        except SigningError as exc:
            return False, str(exc)
    folder = local_certificate_dir()
    if (folder / LOCAL_CHAIN).is_file() and (folder / LOCAL_KEY).is_file():
        try:
            return True, credentials(create=False).describe()
        except SigningError as exc:
            return False, str(exc)
    return True, (f"signed with a local certificate VDub Studio makes on the first export ({folder}): unverified, "
                  f"no one vouches for it; set {ENV_CERT} and {ENV_KEY} to sign with your organisation's certificate")
