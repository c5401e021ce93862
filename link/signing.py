"""MAVLink 2 signing keys: the file behind ``python -m link --signing-key FILE``.

The file normally holds a passphrase (one line). Its key is
``sha256(passphrase)``, the rule MAVProxy uses for ``signing key PASSPHRASE``,
``signing setup PASSPHRASE`` and the lines of ``~/.mavproxy/signing.keys``
(``SigningModule.passphrase_to_key``), so one passphrase on both sides gives
one key. For keys made elsewhere the file may instead hold the key itself:
64 hex digits, or exactly 32 raw bytes.

With a key set, the adapter signs everything it sends and refuses (counts and
logs, rate-limited) every unsigned or wrongly signed frame; see
:mod:`link.adapter`.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

__all__ = ["SigningKeyError", "passphrase_to_key", "key_from_bytes", "load_signing_key", "KEY_BYTES"]

KEY_BYTES = 32  # MAVLink 2 secret key length, bytes


class SigningKeyError(ValueError):
    """The key file is missing, unreadable or empty (one line for the user)."""


def passphrase_to_key(passphrase: str) -> bytes:
    """The 32-byte secret key of ``passphrase``: sha256 of its bytes (MAVProxy's rule).

    MAVProxy encodes the passphrase as ASCII; UTF-8 is the same for ASCII text
    and still gives a key for other text (which MAVProxy would refuse).
    """
    return hashlib.sha256(passphrase.encode("utf-8")).digest()


def key_from_bytes(raw: bytes) -> bytes:
    """The key a key file's content ``raw`` stands for (see the module docstring)."""
    if len(raw) == KEY_BYTES and not raw.strip().isalnum():
        return bytes(raw)  # a raw binary key (text passphrases of 32 characters stay passphrases)
    text = raw.decode("utf-8", "replace").strip()
    if len(text) == 2 * KEY_BYTES:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    if not text:
        raise SigningKeyError("the signing key file is empty")
    return passphrase_to_key(text)  # (MAVProxy's signing.keys and 'signing key' take one word only)


def load_signing_key(path: str | Path) -> bytes:
    """The 32-byte key in the file ``path``; :class:`SigningKeyError` if there is none."""
    p = Path(path)
    if not p.is_file():
        raise SigningKeyError(f"signing key file not found: {p}")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise SigningKeyError(f"signing key file {p}: {exc.strerror or exc}") from exc
    try:
        return key_from_bytes(raw)
    except SigningKeyError as exc:
        raise SigningKeyError(f"{p}: {exc}") from None
