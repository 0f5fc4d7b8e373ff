"""The UDP and TCP sockets of a process and their local addresses, read from ``/proc`` (Linux)."""

from __future__ import annotations

import ipaddress
import os
from typing import NamedTuple


class Socket(NamedTuple):
    protocol: str  # udp, udp6, tcp or tcp6
    address: ipaddress.IPv4Address | ipaddress.IPv6Address  # the local address it is bound to
    port: int
    fd: int  # in the process that holds it


def _address(hex_address: str) -> tuple:
    ip, port = hex_address.split(":")
    raw = bytes.fromhex(ip)
    # /proc/net prints each 32-bit word of the address in the host's (little-endian) byte order
    raw = b"".join(raw[k:k + 4][::-1] for k in range(0, len(raw), 4))
    return ipaddress.ip_address(raw), int(port, 16)


def sockets(pid: int | str = "self") -> list[Socket]:
    """Every UDP and TCP socket the process holds."""
    fds = {}
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:  # closed meanwhile
            continue
        if target.startswith("socket:["):
            fds[target[len("socket:["):-1]] = int(fd)
    found = []
    for protocol in ("udp", "udp6", "tcp", "tcp6"):
        with open(f"/proc/{pid}/net/{protocol}") as table:
            for line in table.read().splitlines()[1:]:
                fields = line.split()
                if fields[9] in fds:
                    found.append(Socket(protocol, *_address(fields[1]), fds[fields[9]]))
    return found


def is_loopback(address) -> bool:
    """127.0.0.0/8, ::1, or an IPv4-mapped loopback address (``::ffff:127.0.0.1``)."""
    return (getattr(address, "ipv4_mapped", None) or address).is_loopback
