"""Who may do what on a run's bus: per-run credentials and the router's access control.

Every session of the stack authenticates to the Zenoh router with a user name and a password
(Zenoh's ``transport/auth/usrpwd``); the router holds the dictionary of every user's password and
enforces ``access_control`` with default deny, one subject per user name. The rules follow the key
layout of :mod:`shared.protocol.topics`, in which every key a process writes names that process:

=========================  =====================================================================
user                       may publish (put) / declare
=========================  =====================================================================
``clock``                  ``tick``, ``info``, ``end``, ``takeover``
``<hid>`` (``agent-0``…,   ``part/<hid>`` (its frames, V2X messages and checkpoints, one sample
``intersection-manager``)  a part: :mod:`shared.protocol.parts`); liveliness token ``alive/<hid>``
``agent`` (compose only)   the same under any process name but the manager's (its replicas'
                           names are their container host names, unknown in advance)
``recorder``, ``metrics``  nothing
=========================  =====================================================================

and every user may subscribe to (and is delivered) the run's keys and liveliness tokens; the
``metrics`` user every run's. Queries, queryables and deletes are allowed to nobody (the stack has
none). Facts measured with eclipse-zenoh 1.10.2 (docs/architecture.md, "Security"): a session
without credentials, or with a wrong password, never connects (its ``open`` times out); a put the
rules do not allow is dropped by the router, silently for the publisher.

``python -m shared.bus.access --write .secrets/bus.env`` writes the variables compose reads.
"""

from __future__ import annotations

import argparse
import json
import os
import secrets
import stat
import sys
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from shared.protocol.topics import ALIVE, END, INFO, MANAGER_HOST, PART, ROOT, TAKEOVER, TICK

CLOCK, RECORDER, METRICS = "clock", "recorder", "metrics"
#: compose's vehicle agents share one user: a replica's name is its container's host name
AGENT_ROLE = "agent"
#: the variables a process's own credentials come in (never a command-line argument: the process
#: list is world-readable, a process's environment only to its user)
USER_VAR, PASSWORD_VAR = "ROWSIM_BUS_USER", "ROWSIM_BUS_PASSWORD"
#: compose: the router's variable for each user's password (``ROWSIM_BUS_PW_CLOCK`` …)
COMPOSE_USERS = (CLOCK, METRICS, MANAGER_HOST, AGENT_ROLE)


class AccessError(ValueError):
    """Credentials or an access file that cannot be used; the message says why."""


@dataclass(frozen=True)
class Credentials:
    """One session's user name and password (the password never in ``repr``)."""

    user: str
    password: str = field(repr=False)

    def env(self) -> dict[str, str]:
        """The variables that hand these credentials to a child process."""
        return {USER_VAR: self.user, PASSWORD_VAR: self.password}

    @staticmethod
    def from_env(env: Mapping[str, str] | None = None) -> Credentials | None:
        """The credentials of ``ROWSIM_BUS_USER``/``ROWSIM_BUS_PASSWORD``; None if neither is set."""
        env = os.environ if env is None else env
        user, password = env.get(USER_VAR, ""), env.get(PASSWORD_VAR, "")
        if not user and not password:
            return None
        if not user or not password:
            missing = USER_VAR if not user else PASSWORD_VAR
            raise AccessError(f"{missing} is not set: bus credentials need both {USER_VAR} and {PASSWORD_VAR}")
        return Credentials(user, password)


def compose_var(user: str) -> str:
    """The compose variable of ``user``'s password: ``ROWSIM_BUS_PW_INTERSECTION_MANAGER`` for
    ``intersection-manager``."""
    return "ROWSIM_BUS_PW_" + user.upper().replace("-", "_")


@dataclass(frozen=True)
class Access:
    """The users of one router and what each may do.

    ``run_id``: the run whose keys the rules name (``"*"``: every run on this router);
    ``hosts``: the publishing processes that have a user of their own (``agent-0`` …, the manager);
    ``agent_role``: one more user, ``agent``, for processes whose names are not known in advance;
    ``passwords``: user name → password, for every user; ``enforce``: False turns the access
    control off (users still authenticate) — only for tests of what the receivers check themselves,
    as if a key could be forged.
    """

    run_id: str
    hosts: tuple[str, ...]
    passwords: Mapping[str, str] = field(repr=False)
    agent_role: bool = False
    enforce: bool = True

    def __post_init__(self) -> None:
        check_name("run id", self.run_id, wildcard=True)
        for name in self.passwords:
            check_name("user name", name)
        missing = [u for u in self.users if u not in self.passwords]
        if missing:
            raise AccessError(f"no password for the bus users {', '.join(missing)}")

    @property
    def users(self) -> tuple[str, ...]:
        return (CLOCK, RECORDER, METRICS, *self.hosts, *((AGENT_ROLE,) if self.agent_role else ()))

    def credentials(self, user: str) -> Credentials:
        if user not in self.passwords:
            raise AccessError(f"no bus user {user!r} in this run's access")
        return Credentials(user, self.passwords[user])

    def dictionary(self) -> str:
        """The router's ``usrpwd`` dictionary file: one ``user:password`` line each."""
        return "".join(f"{u}:{self.passwords[u]}\n" for u in sorted(self.passwords))

    def acl(self) -> dict:
        """The router's ``access_control`` section (JSON): default deny, one subject per user."""
        return access_control(self) if self.enforce else {"enabled": False}

    def to_json(self) -> str:
        return json.dumps(
            {
                "run_id": self.run_id,
                "hosts": list(self.hosts),
                "agent_role": self.agent_role,
                "enforce": self.enforce,
                "passwords": dict(self.passwords),
            }
        )

    @staticmethod
    def from_json(text: str) -> Access:
        try:
            d = json.loads(text)
            hosts, passwords = tuple(map(str, d["hosts"])), {str(k): str(v) for k, v in d["passwords"].items()}
            return Access(str(d["run_id"]), hosts, passwords, bool(d["agent_role"]), d["enforce"] is not False)
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise AccessError(f"not an access file ({type(exc).__name__}: {exc})") from None

    def write(self, path: str | Path) -> Path:
        """Write to a new file only its owner can read (0600)."""
        return write_private(Path(path), self.to_json())

    @staticmethod
    def read(path: str | Path) -> Access:
        return Access.from_json(read_private(Path(path)))


def check_name(what: str, name: str, wildcard: bool = False) -> str:
    """A user name or run id: one key chunk of letters, digits, ``_ . -`` (no ``:``, the
    dictionary's separator); ``wildcard`` also allows ``*``."""
    if wildcard and name == "*":
        return name
    if not name or len(name) > 64 or not all(c.isascii() and (c.isalnum() or c in "_.-") for c in name):
        raise AccessError(f"{what} {name!r}: 1–64 letters, digits, '_', '.' or '-'")
    return name


def generate(run_id: str, hosts: Iterable[str], agent_role: bool = False) -> Access:
    """Fresh random passwords (``secrets``, 192 bits each) for every user of a run."""
    hosts = tuple(hosts)
    users = (CLOCK, RECORDER, METRICS, *hosts, *((AGENT_ROLE,) if agent_role else ()))
    return Access(run_id, hosts, {u: secrets.token_urlsafe(24) for u in users}, agent_role)


def from_compose_env(run_id: str, env: Mapping[str, str] | None = None) -> Access:
    """compose's router: the passwords of ``ROWSIM_BUS_PW_*`` (:func:`write_compose_env`)."""
    env = os.environ if env is None else env
    missing = [compose_var(u) for u in COMPOSE_USERS if not env.get(compose_var(u))]
    if missing:
        raise AccessError(
            f"{', '.join(missing)} not set: generate the bus credentials with "
            "`python -m shared.bus.access --write .secrets/bus.env`, then `compose --env-file .secrets/bus.env up`"
        )
    passwords = {u: env[compose_var(u)] for u in COMPOSE_USERS}
    passwords[RECORDER] = secrets.token_urlsafe(24)  # compose has no recorder: nobody gets it
    return Access(run_id, (MANAGER_HOST,), passwords, agent_role=True)


def write_compose_env(path: Path) -> Path:
    """A compose ``--env-file`` with a fresh password per compose user, 0600."""
    lines = "".join(f"{compose_var(u)}={secrets.token_urlsafe(24)}\n" for u in COMPOSE_USERS)
    return write_private(path, "# rowsim bus credentials: never commit this file\n" + lines)


def write_private(path: Path, text: str) -> Path:
    """Create ``path`` (and its missing parents, 0700) with mode 0600; an existing file is an error."""
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise AccessError(f"{path} exists: remove it first (credentials are never overwritten)") from None
    with os.fdopen(fd, "w") as f:
        f.write(text)
    return path


def read_private(path: Path) -> str:
    """The text of a credentials file, refused if others than its owner may read it."""
    try:
        mode = path.stat().st_mode
        if mode & (stat.S_IRWXG | stat.S_IRWXO):
            raise AccessError(f"{path} is readable by others (mode {stat.S_IMODE(mode):o}): chmod 600 it")
        return path.read_text()
    except OSError as exc:
        raise AccessError(f"cannot read {path}: {exc.strerror}") from None


def _rule(rule_id: str, messages: list[str], flow: str, keys: list[str]) -> dict:
    return {"id": rule_id, "messages": messages, "flows": [flow], "permission": "allow", "key_exprs": keys}


def publisher_keys(run: str, host: str) -> tuple[list[str], list[str]]:
    """The keys ``host`` may put on, and the liveliness token it may declare: its parts only (a
    frame, V2X message or checkpoint published alone under its own key is dropped)."""
    root = f"{ROOT}/{run}"
    return [f"{root}/{PART}/{host}"], [f"{root}/{ALIVE}/{host}"]


def access_control(access: Access) -> dict:
    """The ``access_control`` section for ``access`` (see the module's table)."""
    root = f"{ROOT}/{access.run_id}"
    rules = [
        # a publishing session drops puts that no subscription it was told of matches: without
        # this, the router's clients lost 60-80 % of a burst (measured, 5000 puts)
        _rule("learn-subscribers", ["declare_subscriber"], "egress", [f"{ROOT}/**"]),
        _rule("read-run", ["declare_subscriber"], "ingress", [f"{root}/**"]),
        _rule("deliver-run", ["put"], "egress", [f"{root}/**"]),
        _rule("read-all", ["declare_subscriber"], "ingress", [f"{ROOT}/**"]),
        _rule("deliver-all", ["put"], "egress", [f"{ROOT}/**"]),
        _rule("watch-alive", ["declare_liveliness_subscriber", "liveliness_query"], "ingress", [f"{root}/{ALIVE}/**"]),
        _rule("see-alive", ["liveliness_token"], "egress", [f"{root}/{ALIVE}/**"]),
        _rule("clock", ["put"], "ingress", [f"{root}/{k}" for k in (TICK, INFO, END, TAKEOVER)]),
    ]
    readers = ["learn-subscribers", "read-run", "deliver-run", "watch-alive", "see-alive"]
    policies = {CLOCK: [*readers, "clock"], RECORDER: readers, METRICS: ["read-all", "deliver-all", "see-alive"]}
    for i, host in enumerate(access.hosts):
        puts, token = publisher_keys(access.run_id, host)
        rules += [
            _rule(f"put-{i}", ["put"], "ingress", puts),
            _rule(f"alive-{i}", ["liveliness_token"], "ingress", token),
        ]
        policies[host] = [*readers, f"put-{i}", f"alive-{i}"]
    if access.agent_role:  # any process name but the manager's: an explicit deny wins (measured)
        puts, token = publisher_keys(access.run_id, "*")
        rules += [
            _rule("put-any", ["put"], "ingress", puts),
            _rule("alive-any", ["liveliness_token"], "ingress", token),
        ]
        puts, token = publisher_keys(access.run_id, MANAGER_HOST)
        rules.append(
            dict(_rule("not-manager", ["put", "liveliness_token"], "ingress", puts + token), permission="deny")
        )
        policies[AGENT_ROLE] = [*readers, "put-any", "alive-any", "not-manager"]
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": [{"id": user, "usernames": [user]} for user in policies],
        "policies": [{"id": f"policy-{user}", "rules": r, "subjects": [user]} for user, r in policies.items()],
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m shared.bus.access", description="Generate compose's bus credentials.")
    ap.add_argument("--write", required=True, metavar="PATH", help="new env file (0600), e.g. .secrets/bus.env")
    args = ap.parse_args(argv)
    try:
        path = write_compose_env(Path(args.write))
    except (AccessError, OSError) as exc:
        print(f"{ap.prog}: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}: start the stack with `podman-compose --env-file {path} up` (or docker compose)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
