"""Who may do what on the bridge's OPC UA server: the security policies, the sessions (users of
the users file by password, anonymous viewers only if allowed), the request rules (nothing
writes), and the server's own certificate."""

from __future__ import annotations

import contextvars
import hashlib
import hmac
import logging
import os
import socket
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from asyncua import ua
from asyncua.crypto.cert_gen import setup_self_signed_certificate
from asyncua.crypto.permission_rules import USER_TYPES, PermissionRuleset, User, UserRole
from asyncua.server.user_managers import UserManager
from cryptography.x509.oid import ExtendedKeyUsageOID

from hawt_scada.users import UserEntry, verify_password

LOG = logging.getLogger("hawt_scada")
APP_URI = "urn:hawt:scada:bridge"
POLICIES = {
    "Basic256Sha256_Sign": ua.SecurityPolicyType.Basic256Sha256_Sign,
    "Basic256Sha256_SignAndEncrypt": ua.SecurityPolicyType.Basic256Sha256_SignAndEncrypt,
    "none": ua.SecurityPolicyType.NoSecurity,
}
CALLER: contextvars.ContextVar[User | None] = contextvars.ContextVar("hawt_scada_caller")
_REFUSED = {
    ua.NodeId(i)
    for i in (
        ua.ObjectIds.WriteRequest_Encoding_DefaultBinary,
        ua.ObjectIds.HistoryUpdateRequest_Encoding_DefaultBinary,
        ua.ObjectIds.AddNodesRequest_Encoding_DefaultBinary,
        ua.ObjectIds.DeleteNodesRequest_Encoding_DefaultBinary,
        ua.ObjectIds.AddReferencesRequest_Encoding_DefaultBinary,
        ua.ObjectIds.DeleteReferencesRequest_Encoding_DefaultBinary,
    )
}
_ALLOWED = {ua.NodeId(i) for i in USER_TYPES} - _REFUSED


@dataclass
class Settings:
    """The bridge's OPC UA settings (the scenario's ``scada`` block)."""

    endpoint: str = "opc.tcp://127.0.0.1:4840/hawt"
    allow_anonymous: bool = False
    security: tuple[str, ...] = ("Basic256Sha256_Sign", "Basic256Sha256_SignAndEncrypt")
    certificate_dir: str = "~/.local/share/hawt/scada/pki"
    chatter_max_changes: int = 5
    chatter_window: float = 60.0
    state_file: str | None = None  # acknowledgements kept across restarts
    trusted_certificates: str | None = None  # client-certificate trust list (hawt_scada.trust)

    @classmethod
    def from_config(cls, scada: dict[str, Any]) -> Settings:
        """From the validated ``scada`` block of a scenario."""
        return cls(
            endpoint=scada["endpoint"],
            allow_anonymous=scada["allow_anonymous"],
            security=tuple(scada["security"]),
            certificate_dir=scada["certificate_dir"],
            chatter_max_changes=scada["chatter_max_changes"],
            chatter_window=scada["chatter_window"],
            state_file=scada["state_file"],
            trusted_certificates=scada.get("trusted_certificates"),
        )


class Users(UserManager):
    """Sessions: users of the file by password; anonymous only if allowed (as a viewer)."""

    def __init__(self, users: dict[str, UserEntry], allow_anonymous: bool, counters: dict) -> None:
        self.users, self.allow_anonymous, self.counters = users, allow_anonymous, counters
        # passwords that passed scrypt once, as HMACs under a per-process random key, so that
        # 50 clients connecting at once do not cost 50 scrypt runs on the server's loop
        self._key = os.urandom(32)
        self._verified: dict[str, bytes] = {}

    def get_user(  # noqa: D102 - asyncua's UserManager
        self,
        iserver: Any,
        username: str | None = None,
        password: str | None = None,
        certificate: Any = None,
    ) -> User | None:
        if username is None:
            if self.allow_anonymous:  # only username and anonymous tokens are offered
                return User(role=UserRole.Anonymous)
            self.counters["sessions_refused"] += 1
            LOG.warning("refused an anonymous session (anonymous access is off)")
            return None
        entry = self.users.get(username)
        tag = hmac.new(self._key, (password or "").encode(), hashlib.sha256).digest()
        if entry is not None and hmac.compare_digest(self._verified.get(username, b""), tag):
            pass  # verified before: skip the (deliberately slow) scrypt
        elif entry is None or not verify_password(password or "", entry.password_hash):
            self.counters["sessions_refused"] += 1
            LOG.warning(
                "refused user %r: %s",
                username[:64],
                "unknown user" if entry is None else "wrong password",
            )
            return None
        else:
            self._verified[username] = tag
        self.counters["sessions"] += 1
        LOG.info("session for user %r (%s)", username, entry.role)
        return User(role=UserRole.User, name=username)


class Roles(PermissionRuleset):
    """Per request: nothing writes; remembers the caller for the method callbacks."""

    def check_validity(  # noqa: D102 - asyncua's PermissionRuleset
        self, user: User | None, action_type_id: ua.NodeId, body: Any
    ) -> bool:
        CALLER.set(user)
        return action_type_id in _ALLOWED and user is not None


async def ensure_certificate(directory: Path) -> tuple[Path, Path]:
    """The server's private key and self-signed certificate, generated on first start."""
    directory.mkdir(parents=True, exist_ok=True, mode=0o700)
    key, cert = directory / "server_key.pem", directory / "server_cert.der"
    await setup_self_signed_certificate(
        key,
        cert,
        APP_URI,
        socket.gethostname(),
        [ExtendedKeyUsageOID.SERVER_AUTH],
        {"countryName": "DK", "organizationName": "HAWT FDI", "commonName": "hawt scada bridge"},
    )
    os.chmod(key, 0o600)
    return key, cert
