"""Users of the bridge: a YAML file of names, salted password hashes and roles.

File format (``hawt scada --hash-password`` prints the ``password`` value)::

    users:
      - name: alice
        password: scrypt$16384$8$1$<salt hex>$<hash hex>
        role: operator        # viewer (read, subscribe) | operator (plus acknowledge)

Hashes are scrypt (RFC 7914) with a random 16-byte salt; verification is constant-time
(``hmac.compare_digest``). A malformed file is refused with a message naming the entry.
"""

from __future__ import annotations

import hashlib
import hmac
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from hawt_common.config import ConfigError

ROLES = ("viewer", "operator")
_N, _R, _P, _DKLEN = 16384, 8, 1, 32


class UsersError(ConfigError):
    """A users file that cannot be used (the message names the entry and the problem)."""


@dataclass(frozen=True)
class UserEntry:
    """One user: name, password hash string and role."""

    name: str
    password_hash: str
    role: str


def hash_password(password: str, salt: bytes | None = None) -> str:
    """A salted scrypt hash of ``password``, as ``scrypt$N$r$p$salt$hash`` (hex)."""
    salt = os.urandom(16) if salt is None else salt
    digest = hashlib.scrypt(password.encode(), salt=salt, n=_N, r=_R, p=_P, dklen=_DKLEN)
    return f"scrypt${_N}${_R}${_P}${salt.hex()}${digest.hex()}"


def verify_password(password: str, encoded: str) -> bool:
    """Whether ``password`` matches the hash string (False for a malformed one)."""
    try:
        kind, n, r, p, salt, digest = encoded.split("$")
        if kind != "scrypt":
            return False
        n_, r_, p_ = int(n), int(r), int(p)
        if not (2 <= n_ <= 1 << 20 and 1 <= r_ <= 32 and 1 <= p_ <= 16):
            return False
        expected = bytes.fromhex(digest)
        got = hashlib.scrypt(
            password.encode(),
            salt=bytes.fromhex(salt),
            n=n_,
            r=r_,
            p=p_,
            dklen=len(expected),
            maxmem=256 << 20,
        )
    except (ValueError, TypeError, MemoryError):
        return False
    return hmac.compare_digest(got, expected)


def check_users(scada: dict[str, Any]) -> dict[str, UserEntry]:
    """The users of a validated ``scada`` block (none without a file), or :class:`UsersError`
    naming the field: what ``hawt scada`` and ``hawt launch --scada`` check before anything
    starts (``scada.users: FILE: users[1].role: expected one of ...``)."""
    if not scada.get("users"):
        return {}
    try:
        return load_users(Path(scada["users"]).expanduser())
    except UsersError as exc:
        raise UsersError(f"scada.users: {exc}") from None


def load_users(path: str | Path) -> dict[str, UserEntry]:
    """The users of a YAML users file, by name; :class:`UsersError` for a bad file."""
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise UsersError(f"{path}: cannot read the users file ({exc.strerror})") from None
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise UsersError(f"{path}: not a YAML users file ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("users"), list):
        raise UsersError(f"{path}: expected a mapping with a list 'users'")
    users: dict[str, UserEntry] = {}
    for i, item in enumerate(data["users"]):
        where = f"{path}: users[{i}]"
        if not isinstance(item, dict):
            raise UsersError(f"{where}: expected a mapping with name, password, role")
        for key in ("name", "password", "role"):
            if key not in item:
                raise UsersError(f"{where}.{key}: missing (expected name, password, role)")
        unknown = sorted(str(k) for k in item if k not in ("name", "password", "role"))
        if unknown:
            raise UsersError(f"{where}: unknown key {unknown[0]!r} (expected name, password, role)")
        name, hashed, role = item["name"], item["password"], item["role"]
        if not isinstance(name, str) or not name:
            raise UsersError(f"{where}.name: expected a non-empty string")
        if name in users:
            raise UsersError(f"{where}.name: duplicate user {name!r}")
        if (
            not isinstance(hashed, str)
            or not hashed.startswith("scrypt$")
            or hashed.count("$") != 5
        ):
            raise UsersError(
                f"{where}.password: expected a salted hash scrypt$N$r$p$salt$hash "
                "(hawt scada --hash-password), not a plain password"
            )
        if role not in ROLES:
            raise UsersError(f"{where}.role: expected one of {list(ROLES)}, found {role!r}")
        users[name] = UserEntry(name, hashed, role)
    return users
