"""Per-run bus credentials and the router's access control, without a router: which keys each
user's rules let it publish, matched with Zenoh's own key-expression inclusion."""

from __future__ import annotations

import dataclasses
import stat

import pytest
import zenoh

from shared.bus.access import (
    AGENT_ROLE,
    Access,
    AccessError,
    Credentials,
    compose_var,
    from_compose_env,
    generate,
    read_private,
    write_compose_env,
)
from shared.protocol.topics import MANAGER_HOST, Topics

RUN = "r1"
HOSTS = ("agent-0", "agent-1", MANAGER_HOST)


def may_put(access: Access, user: str, key: str) -> bool:
    """Whether ``user``'s rules allow a put on ``key`` into the router (ingress): an allow rule
    matches and no deny rule does (an explicit deny wins over an allow, measured on a router)."""
    acl = access.acl()
    rules = {r["id"]: r for r in acl["rules"]}
    (policy,) = [p for p in acl["policies"] if p["subjects"] == [user]]
    matching = [
        rules[r]["permission"]
        for r in policy["rules"]
        if "put" in rules[r]["messages"]
        and "ingress" in rules[r]["flows"]
        and any(zenoh.KeyExpr(k).includes(zenoh.KeyExpr(key)) for k in rules[r]["key_exprs"])
    ]
    return "allow" in matching and "deny" not in matching


def keys_of(t: Topics, host: str) -> list[str]:
    """The keys a process publishes on: its parts (frames, V2X messages, checkpoints inside)."""
    return [t.part(host)]


def alone_keys(t: Topics, host: str) -> list[str]:
    """A part's messages under their own keys: only ever inside a part, never put alone."""
    return [t.frame(host), f"{t.v2x}/{host}/rwa/7", t.checkpoint(host)]


def test_each_user_may_publish_exactly_its_own_keys():
    access = generate(RUN, HOSTS)
    t = Topics(RUN)
    clock_keys = [t.tick, t.info, t.end, t.takeover]
    every = clock_keys + [k for h in HOSTS for k in keys_of(t, h) + alone_keys(t, h)]
    allowed = {"clock": clock_keys, **{h: keys_of(t, h) for h in HOSTS}, "recorder": [], "metrics": []}
    for user, own in allowed.items():
        assert [k for k in every if may_put(access, user, k)] == own, user
    other_run = Topics("r2")
    assert not may_put(access, "clock", other_run.tick)
    assert not may_put(access, "agent-0", other_run.part("agent-0"))


def test_acl_is_default_deny_with_a_subject_per_user():
    access = generate(RUN, HOSTS)
    acl = access.acl()
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert sorted(s["id"] for s in acl["subjects"]) == sorted(access.users)
    assert all(s["usernames"] == [s["id"]] for s in acl["subjects"])
    assert not any({"query", "reply", "declare_queryable", "delete"} & set(r["messages"]) for r in acl["rules"])


def test_compose_agent_role_publishes_under_any_process_name():
    env = {compose_var(u): f"pw-{u}" for u in ("clock", "metrics", MANAGER_HOST, AGENT_ROLE)}
    access = from_compose_env("demo", env)
    t = Topics("demo")
    assert may_put(access, AGENT_ROLE, t.part("c0ffee-12"))
    assert not may_put(access, AGENT_ROLE, t.frame("c0ffee-12"))
    assert not may_put(access, AGENT_ROLE, t.tick)
    assert not any(may_put(access, AGENT_ROLE, k) for k in keys_of(t, MANAGER_HOST))
    assert all(may_put(access, MANAGER_HOST, k) for k in keys_of(t, MANAGER_HOST))
    assert access.credentials(AGENT_ROLE).password == "pw-agent"
    with pytest.raises(AccessError, match="ROWSIM_BUS_PW_CLOCK"):
        from_compose_env("demo", {k: v for k, v in env.items() if k != "ROWSIM_BUS_PW_CLOCK"})


def test_passwords_are_random_per_run_and_never_shown():
    a, b = generate(RUN, HOSTS), generate(RUN, HOSTS)
    assert len(set(a.passwords.values())) == len(a.passwords)
    assert not set(a.passwords.values()) & set(b.passwords.values())
    pw = a.passwords["clock"]
    assert pw not in repr(a) and pw not in repr(a.credentials("clock"))
    assert a.dictionary().count("\n") == len(a.users) and f"clock:{pw}\n" in a.dictionary()


def test_access_file_round_trip_is_private(tmp_path):
    access = generate(RUN, HOSTS)
    path = access.write(tmp_path / "sub" / "access.json")
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    assert stat.S_IMODE(path.parent.stat().st_mode) == 0o700
    assert Access.read(path) == access
    open_one = dataclasses.replace(access, enforce=False)
    assert Access.from_json(open_one.to_json()) == open_one and open_one.acl() == {"enabled": False}
    with pytest.raises(AccessError, match="exists"):
        access.write(path)
    path.chmod(0o644)
    with pytest.raises(AccessError, match="readable by others"):
        Access.read(path)


def test_bad_access_input_is_a_clear_error(tmp_path):
    (tmp_path / "bad").write_text("{}")
    (tmp_path / "bad").chmod(0o600)
    with pytest.raises(AccessError, match="not an access file"):
        Access.read(tmp_path / "bad")
    with pytest.raises(AccessError, match="cannot read"):
        read_private(tmp_path / "missing")
    with pytest.raises(AccessError, match="user name"):
        generate(RUN, ["bad:name"])
    with pytest.raises(AccessError, match="run id"):
        generate("a/b", HOSTS)


def test_credentials_from_the_environment():
    assert Credentials.from_env({}) is None
    assert Credentials.from_env({"ROWSIM_BUS_USER": "clock", "ROWSIM_BUS_PASSWORD": "x"}) == Credentials("clock", "x")
    with pytest.raises(AccessError, match="ROWSIM_BUS_PASSWORD"):
        Credentials.from_env({"ROWSIM_BUS_USER": "clock"})


def test_compose_env_file(tmp_path):
    path = write_compose_env(tmp_path / ".secrets" / "bus.env")
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    env = dict(line.split("=", 1) for line in path.read_text().splitlines() if not line.startswith("#"))
    assert sorted(env) == sorted(compose_var(u) for u in ("clock", "metrics", MANAGER_HOST, AGENT_ROLE))
    assert from_compose_env("demo", env).passwords["clock"] == env["ROWSIM_BUS_PW_CLOCK"]
