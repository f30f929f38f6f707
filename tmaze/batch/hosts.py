"""The hosts of `tmaze batch --hosts`: how they are written, and the list a sweep runs on.

A host is written as SSH writes it: `name`, `user@name` or `user@name:port`, where `name` may be an
alias of the user's `~/.ssh/config` (its HostName, User, Port and IdentityFile then apply, as in
`ssh name`). `--hosts` and the spec's `hosts = [...]` take those forms; a hosts file
(`--hosts-file`) takes one a line, with an optional worker count at the end: `lab1:4` is four
worker processes on lab1, `alice@lab2:2222:4` four on port 2222. Blank lines and `#` comments
are skipped.

Nothing here touches the network: tmaze.batch.ssh_cluster checks and uses the hosts.
"""

import os
import re
from dataclasses import dataclass

from tmaze.core.errors import TmazeError

MAX_HOSTS = 1000
MAX_HOSTS_FILE_BYTES = 1 << 20
MAX_WORKERS_PER_HOST = 256
"""More worker processes than this on one host is a typo (or a port written as a count)."""

_NAME = re.compile(r"^[A-Za-z0-9_.\-]+$")
_USER = re.compile(r"^[A-Za-z0-9_.\-]+$")


@dataclass(frozen=True)
class Host:
    text: str
    """As the user wrote it, without the worker count: the name every message uses."""
    name: str
    """The host name or ssh-config alias that SSH connects to."""
    user: str | None = None
    port: int | None = None
    workers: int | None = None
    """Worker processes on this host (None: one)."""

    def connect_options(self) -> dict:
        """asyncssh.connect keywords beyond the host name (the rest comes from ~/.ssh/config)."""
        options = {}
        if self.user:
            options["username"] = self.user
        if self.port:
            options["port"] = self.port
        return options


def _number(text: str, what: str, where: str, top: int) -> int:
    if not text.isdigit() or not 1 <= int(text) <= top:
        raise TmazeError(f"{where}: {what} must be an integer 1..{top}, not {text!r}")
    return int(text)


def parse_host(text: str, where: str = "--hosts", counts: bool = False) -> Host:
    """`[user@]name[:port]` (and `[:N]` at the end when `counts`) as a Host; TmazeError naming
    `where` otherwise."""
    original = text
    text = text.strip()
    label = f"{where}: {original!r}"
    if not text:
        raise TmazeError(f"{where}: an empty host name")
    workers = None
    parts = text.split(":")
    if counts and len(parts) > 1:
        workers = _number(parts.pop(), "a worker count", label, MAX_WORKERS_PER_HOST)
    if len(parts) > 2:
        raise TmazeError(f"{label}: expected [user@]host[:port]" + ("[:N]" if counts else ""))
    port = _number(parts[1], "a port", label, 65535) if len(parts) == 2 else None
    user, _, name = parts[0].rpartition("@")
    if not _NAME.match(name) or name.startswith("-"):
        raise TmazeError(f"{label}: {name!r} is not a host name")
    if user and not _USER.match(user):
        raise TmazeError(f"{label}: {user!r} is not a user name")
    shown = parts[0] + (f":{port}" if port else "")
    return Host(text=shown, name=name, user=user or None, port=port, workers=workers)


def parse_hosts(items, where: str = "--hosts") -> list[Host]:
    """A comma-separated --hosts value, or the spec's list, as Hosts (each once)."""
    if isinstance(items, str):
        items = items.split(",")
    hosts = [parse_host(item, where) for item in items]
    return _unique(hosts, where)


def read_hosts_file(path) -> list[Host]:
    """A hosts file: one `[user@]host[:port][:N]` a line; `#` starts a comment."""
    from tmaze.core.io import read_regular

    path = os.fspath(path)
    try:
        text = read_regular(path, MAX_HOSTS_FILE_BYTES, what="hosts file").decode("utf-8")
    except UnicodeDecodeError:
        raise TmazeError(f"{path}: not UTF-8 text") from None
    hosts = []
    for number, line in enumerate(text.splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if line:
            hosts.append(parse_host(line, f"{path}:{number}", counts=True))
    if not hosts:
        raise TmazeError(f"{path}: names no host")
    return _unique(hosts, path)


def _unique(hosts: list[Host], where: str) -> list[Host]:
    if len(hosts) > MAX_HOSTS:
        raise TmazeError(f"{where}: {len(hosts)} hosts is more than {MAX_HOSTS}")
    seen = set()
    for host in hosts:
        if host.text in seen:
            raise TmazeError(f"{where}: {host.text} is listed twice (give it :N workers instead)")
        seen.add(host.text)
    return hosts
