"""The client-certificate trust list of the bridge (``scada.trusted_certificates``).

With a directory given, only a client whose certificate (or its issuing CA) is in it may create
a session with a certificate, i.e. every Sign or SignAndEncrypt session: asyncua's TrustStore
and CertificateValidator (OPC UA Part 4, 6.1.3: validity period, application URI, key usage,
extended key usage "client auth", trust, revocation), called at CreateSession. A refused client
gets BadCertificateUntrusted (or the failed check's code), is logged and counted in
``sessions_refused``; the bridge goes on. Without a directory any client certificate that opens
a secure channel is accepted (the users file still decides who may log in).

The directory holds DER (``.der``) or PEM (``.pem``, ``.crt``) certificates; it is read at
start, and a missing or certificate-less directory is refused up front, naming the field.
"""

from __future__ import annotations

import logging
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

from hawt_common.config import ConfigError

LOG = logging.getLogger("hawt_scada")
CERT_SUFFIXES = (".der", ".pem", ".crt")


class TrustError(ConfigError):
    """A trust-list directory that cannot be used (the message names the field)."""


def check_trusted_dir(scada: dict[str, Any]) -> Path | None:
    """The trust-list directory of a validated ``scada`` block (None: not configured), or
    :class:`TrustError` if it is missing, not a directory or holds no certificate."""
    raw = scada.get("trusted_certificates")
    if not raw:
        return None
    path = Path(raw).expanduser()
    where = f"scada.trusted_certificates: {raw}"
    if not path.is_dir():
        raise TrustError(f"{where}: expected a directory of client certificates, found none")
    certs = [p for p in path.iterdir() if p.suffix.lower() in CERT_SUFFIXES]
    if not certs:
        raise TrustError(
            f"{where}: expected client certificates ({', '.join(CERT_SUFFIXES)}), found none"
        )
    return path


async def client_validator(
    directory: Path, counters: dict[str, int]
) -> Callable[[Any, Any], Awaitable[None]]:
    """The CreateSession hook: validate the client certificate against ``directory``."""
    from asyncua.common.utils import ServiceError
    from asyncua.crypto.truststore import TrustStore
    from asyncua.crypto.validator import CertificateValidator, CertificateValidatorOptions

    store = TrustStore([directory], [])
    await store.load()
    opts = CertificateValidatorOptions
    validator = CertificateValidator(opts.TRUSTED_VALIDATION | opts.PEER_CLIENT, store)

    async def validate(certificate: Any, app_description: Any) -> None:
        try:
            await validator.validate(certificate, app_description)
        except ServiceError:
            counters["sessions_refused"] += 1
            LOG.warning(
                "refused a client certificate (%s, %s): not in the trust list %s",
                certificate.subject.rfc4514_string()[:200],
                str(app_description.ApplicationUri)[:200],
                directory,
            )
            raise

    return validate
