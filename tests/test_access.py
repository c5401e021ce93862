"""The zenoh credential and access-control list (controller.transport.access), without processes.

The processes are in tests/test_security.py; here: the credential file's
form and permissions, that a state folder's credential is made once even by
racing processes, and that the access-control list covers every key of
controller.transport.keys with the roles the processes really have.
"""

from __future__ import annotations

import inspect
import multiprocessing
import os
import stat

import pytest

from controller.transport.access import (
    ROLES, CredentialError, ZenohAuth, acl_config, ensure_credential, load_credential, make_credential)
from controller.transport.bus import BusConfig
from controller.transport.keys import ANSWERERS, PUBLISHERS, QUERIERS, Keys
from controller.transport.statedir import StateDirError, private_dir


def test_credential_is_private_and_has_every_role(tmp_path):
    c = make_credential(tmp_path / "state" / "zenoh.credential")
    assert stat.S_IMODE(c.path.stat().st_mode) == 0o600
    assert stat.S_IMODE(c.path.parent.stat().st_mode) == 0o700
    lines = c.path.read_text().splitlines()
    assert [ln.split(":")[0] for ln in lines] == list(ROLES)  # zenoh's dictionary format, user:password
    assert len({c.password(r) for r in ROLES}) == len(ROLES) and all(len(c.password(r)) == 64 for r in ROLES)
    assert load_credential(c.path) == c
    with pytest.raises(FileExistsError):
        make_credential(c.path)  # never overwritten


@pytest.mark.parametrize("mode", [0o644, 0o640, 0o604, 0o660])
def test_a_credential_others_can_open_is_refused(tmp_path, mode):
    c = make_credential(tmp_path / "zenoh.credential")
    os.chmod(c.path, mode)
    with pytest.raises(CredentialError, match="chmod 600"):
        load_credential(c.path)


def test_malformed_or_missing_credentials_are_one_line_errors(tmp_path):
    f = tmp_path / "c"
    for text, what in (("sim:a\ncontroller:b\n", "no password for link, operator, observer"), ("nonsense\n", "line 1")):
        f.write_text(text)
        os.chmod(f, 0o600)
        with pytest.raises(CredentialError, match=what):
            load_credential(f)
    with pytest.raises(CredentialError, match="No such file"):
        load_credential(tmp_path / "missing")


def test_a_state_folder_others_can_write_is_refused(tmp_path):
    d = tmp_path / "open"
    d.mkdir()
    os.chmod(d, 0o777)
    with pytest.raises(StateDirError, match="chmod 700"):
        private_dir(d)


def _ensure(path, q):
    q.put(ensure_credential(path).passwords)


def test_racing_processes_make_one_credential(tmp_path):
    path = tmp_path / "state" / "zenoh.credential"
    ctx = multiprocessing.get_context("spawn")
    q = ctx.Queue()
    procs = [ctx.Process(target=_ensure, args=(path, q)) for _ in range(6)]
    for p in procs:
        p.start()
    got = [q.get(timeout=60) for _ in procs]
    for p in procs:
        p.join(60)
    assert all(g == got[0] for g in got)
    assert [f.name for f in path.parent.iterdir()] == ["zenoh.credential"]  # nothing left aside


def test_access_control_covers_every_key_with_the_roles_that_use_it():
    keys = Keys("1")
    leaves = {name for name, v in inspect.getmembers(Keys, lambda m: isinstance(m, property))} - {"prefix"}
    assert leaves == set(PUBLISHERS) | set(ANSWERERS), "a key without its writers in controller/transport/keys.py"
    assert set(QUERIERS) == set(ANSWERERS)
    for leaf in leaves:
        assert getattr(keys, leaf) == f"vtol/1/{leaf}"
    acl = acl_config()
    assert acl["enabled"] and acl["default_permission"] == "allow"
    rules = {r["id"]: r for r in acl["rules"]}
    assert all(r["permission"] == "deny" and r["flows"] == ["ingress"] for r in rules.values())
    denied_put = {role: set(rules.get(f"{role}-no-put", {}).get("key_exprs", [])) for role in ROLES}
    assert "vtol/*/command" not in denied_put["controller"] and "vtol/*/command" in denied_put["link"]
    assert "vtol/*/command" in denied_put["sim"] and "vtol/*/state" in denied_put["controller"]
    assert "vtol/*/state" not in denied_put["sim"]
    assert rules["observer-no-write"]["key_exprs"] == ["**"]
    assert rules["link-no-answer"]["key_exprs"] == ["vtol/*/clock", "vtol/*/request", "vtol/*/sim_params"]
    # what runs the stack queries the clock and the controller (status, flush), and writes nothing
    assert rules["operator-no-query"]["key_exprs"] == ["vtol/*/sim_params"]
    assert "vtol/*/clock" in rules["link-no-query"]["key_exprs"]
    assert set(rules["operator-no-put"]["key_exprs"]) == {f"vtol/*/{k}" for k in PUBLISHERS}
    assert rules["operator-no-answer"]["key_exprs"] == ["vtol/*/clock", "vtol/*/request", "vtol/*/sim_params"]
    assert rules["sim-no-token"]["key_exprs"] == ["vtol/*/alive/controller", "vtol/*/alive/link"]
    every_policy_has_its_subject = all(p["subjects"] == [f"user-{p['rules'][0].split('-no-')[0]}"]
                                       for p in acl["policies"])
    assert every_policy_has_its_subject


def test_the_authenticated_config_is_accepted_by_zenoh(tmp_path):
    import zenoh

    c = make_credential(tmp_path / "zenoh.credential")
    d = BusConfig(auth=ZenohAuth(c, "sim")).to_dict()
    assert d["transport"]["auth"]["usrpwd"] == {"user": "sim", "password": c.password("sim"),
                                                "dictionary_file": str(c.path)}
    assert d["transport"]["link"]["tx"]["lease"] > 0 and d["access_control"]["enabled"]
    s = zenoh.open(BusConfig(auth=ZenohAuth(c, "sim")).to_zenoh())  # zenoh takes every field
    s.close()
    with pytest.raises(ValueError):
        ZenohAuth(c, "root")
