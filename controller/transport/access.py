"""Who may join a vehicle's zenoh sessions, and what each process may do there.

Authentication
--------------
zenoh's own user/password authentication (``transport.auth.usrpwd``): a
process that opens a connection proves it knows the password of its user
(an HMAC of the password keyed by the listener's random nonce; the password
itself never travels), and a listener accepts only the users of its
dictionary file. The users are the roles, ``sim``, ``controller``, ``link``,
``operator`` (what runs the stack: the launcher and :class:`sitl.api.Vehicle`,
which query the clock, the controller's status and the record flush) and
``observer`` (read-only: tools, tests).

The credential is one file in zenoh's dictionary format, one
``role:password`` line per role, 256 random bits each, mode 0600: made per
run by the launcher (in the run's folder) or once per state folder
(``--state-dir``, default :func:`controller.transport.statedir.default_state_dir`)
when a process is started on its own, and handed to the three processes as
``--zenoh-credential FILE``. A file that other users can read is refused.
Another user of the machine cannot read it, so cannot open a session with
any of the three: the listener closes the connection during the handshake.
(Only the side that accepts a connection checks: a process that connects
does not learn who answered. With the stock zenoh an impostor listening on a
port first would still fail the handshake; a modified one could not be told
apart. TLS with client and server certificates would, at the price measured
in ``benchmarks/README.md``.)

Access control
--------------
zenoh's access-control list (``access_control``), the same in every process
(:func:`acl_config`), built from :data:`controller.transport.keys.PUBLISHERS`,
:data:`~controller.transport.keys.ANSWERERS`,
:data:`~controller.transport.keys.QUERIERS` and the liveliness tokens: what
comes in from an authenticated user that is not that key's role is dropped
(only the controller puts ``command``, only the simulator ``state``,
``telemetry`` and ``battery``, only the controller answers ``request``, only
the adapter queries it, each role holds only its own ``alive/<role>``; the
observer may only subscribe). A user is known on the accepting side of a
connection, so this is enforced by the listeners: the simulator (every
command reaches the plant through it) and the controller (every request).
The default permission is *allow* so that what a process hears on the
connections it opened itself (the remote user is unknown there) still flows;
those remotes passed the listener's check of the other side.

``--zenoh-config FILE`` replaces all of this with the file's own settings.
"""

from __future__ import annotations

import os
import secrets
from dataclasses import dataclass
from pathlib import Path

from controller.transport.keys import ANSWERERS, PUBLISHERS, QUERIERS, TOKEN_ROLES
from controller.transport.statedir import StateDirError, check_private_file, default_state_dir, private_dir

__all__ = [
    "CredentialError",
    "Credential",
    "ZenohAuth",
    "ROLES",
    "CREDENTIAL_FILE",
    "make_credential",
    "load_credential",
    "ensure_credential",
    "default_credential_path",
    "acl_config",
]

ROLES = ("sim", "controller", "link", "operator", "observer")
CREDENTIAL_FILE = "zenoh.credential"  # in the state folder or the run's folder
PASSWORD_BYTES = 32  # random bytes per role, written as 64 hex digits


class CredentialError(StateDirError):
    """The credential file is missing, malformed or open to other users (one line for the user)."""


@dataclass(frozen=True)
class Credential:
    """The users and passwords of one run, and the 0600 file they are in (zenoh's dictionary file).

    Parameters
    ----------
    path : Path
        The file (zenoh reads it itself as ``dictionary_file``).
    passwords : tuple of (role, password)
        One entry per role of :data:`ROLES`.
    """

    path: Path
    passwords: tuple[tuple[str, str], ...]

    def password(self, role: str) -> str:
        """The password of ``role``; ``KeyError`` for a role the file does not have."""
        return dict(self.passwords)[role]


def _parse(path: Path, text: str) -> Credential:
    entries: dict[str, str] = {}
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        user, sep, pw = line.strip().partition(":")
        if not sep or not user or not pw or any(c in pw for c in ":;= \t"):
            raise CredentialError(f"zenoh credential {path}, line {n}: expected role:password")
        entries[user] = pw
    missing = [r for r in ROLES if r not in entries]
    if missing:
        raise CredentialError(f"zenoh credential {path}: no password for {', '.join(missing)}")
    return Credential(path, tuple((r, entries[r]) for r in ROLES))


def load_credential(path: str | os.PathLike) -> Credential:
    """Read the credential file ``path``: ours, 0600, a password for every role."""
    p = Path(path).absolute()
    try:
        check_private_file(p, "zenoh credential")
        text = p.read_text(encoding="ascii")
    except StateDirError as exc:
        raise CredentialError(str(exc)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CredentialError(f"zenoh credential {p}: {getattr(exc, 'strerror', None) or exc}") from exc
    return _parse(p, text)


def make_credential(path: str | os.PathLike) -> Credential:
    """Write a new credential to ``path`` (0600; its folder is made owner-only). Refuses to overwrite.

    The file appears complete or not at all (written aside, then hard-linked
    into place), so processes started together never read half of it.
    """
    p = Path(path).absolute()
    private_dir(p.parent)
    text = "".join(f"{role}:{secrets.token_hex(PASSWORD_BYTES)}\n" for role in ROLES)
    tmp = p.with_name(f".{p.name}.{os.getpid()}.{secrets.token_hex(4)}")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    try:
        with os.fdopen(fd, "w", encoding="ascii") as f:
            f.write(text)
        os.link(tmp, p)  # FileExistsError if there is one already
    finally:
        tmp.unlink(missing_ok=True)
    return _parse(p, text)


def ensure_credential(path: str | os.PathLike) -> Credential:
    """The credential in ``path``, made first if there is none (several processes may race: one wins)."""
    p = Path(path).absolute()
    if not p.exists():
        try:
            return make_credential(p)
        except FileExistsError:
            pass  # another process made it meanwhile
        except OSError as exc:
            raise CredentialError(f"cannot make the zenoh credential {p}: {exc.strerror or exc}") from exc
    return load_credential(p)


def default_credential_path(state_dir: str | os.PathLike | None = None) -> Path:
    """``<state_dir>/zenoh.credential`` (the per-user state folder when ``state_dir`` is None)."""
    return Path(state_dir if state_dir is not None else default_state_dir()) / CREDENTIAL_FILE


# --------------------------------------------------------------------------
# Access control
# --------------------------------------------------------------------------
_DATA = ["put", "delete"]
_ANSWER = ["declare_queryable", "reply"]
_OBSERVER_DENIED = ["put", "delete", "query", "declare_queryable", "reply", "liveliness_token"]


def _leaves(table: dict[str, tuple[str, ...]], role: str) -> list[str]:
    return [f"vtol/*/{leaf}" for leaf, roles in sorted(table.items()) if role not in roles]


def acl_config() -> dict:
    """zenoh's ``access_control`` section: each role may write only what its role writes.

    For every authenticated user, the keys of :data:`controller.transport.keys.PUBLISHERS`
    it may not put on, the queryables it may not answer, the queries it may not
    send and the liveliness tokens that are not its own are denied on ingress;
    the observer is denied every write. Everything else is allowed (see the
    module docstring for why allow is the default).
    """
    rules: list[dict] = []
    policies: list[dict] = []
    subjects = [{"id": f"user-{role}", "usernames": [role]} for role in ROLES]

    def deny(role: str, what: str, messages: list[str], keys: list[str]) -> None:
        if keys:
            rid = f"{role}-no-{what}"
            rules.append({"id": rid, "messages": messages, "flows": ["ingress"], "permission": "deny",
                          "key_exprs": keys})
            policies.append({"id": f"policy-{rid}", "rules": [rid], "subjects": [f"user-{role}"]})

    for role in (*TOKEN_ROLES, "operator"):
        deny(role, "put", _DATA, _leaves(PUBLISHERS, role))
        deny(role, "answer", _ANSWER, _leaves(ANSWERERS, role))
        deny(role, "query", ["query"], _leaves(QUERIERS, role))
        deny(role, "token", ["liveliness_token"], [f"vtol/*/alive/{r}" for r in TOKEN_ROLES if r != role])
    deny("observer", "write", _OBSERVER_DENIED, ["**"])
    return {"enabled": True, "default_permission": "allow", "rules": rules, "subjects": subjects,
            "policies": policies}


@dataclass(frozen=True)
class ZenohAuth:
    """A process's identity in its zenoh configuration: its role and the run's credential.

    Parameters
    ----------
    credential : Credential
        The run's users and passwords (its file is zenoh's dictionary).
    role : str
        One of :data:`ROLES`: the user this process authenticates as.
    """

    credential: Credential
    role: str

    def __post_init__(self) -> None:
        if self.role not in ROLES:
            raise ValueError(f"zenoh role must be one of {ROLES}, not {self.role!r}")

    def to_dict(self) -> dict:
        """The configuration fragments: ``transport.auth.usrpwd`` and ``access_control``."""
        return {
            "transport": {"auth": {"usrpwd": {"user": self.role, "password": self.credential.password(self.role),
                                              "dictionary_file": str(self.credential.path)}}},
            "access_control": acl_config(),
        }
