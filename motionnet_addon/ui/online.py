"""Blender's rule for the network: check `bpy.app.online_access` before reaching another machine.

One test for every address the add-on may be given (a robot's socket:// or rfc2217:// URL, a Dask
scheduler's tcp://host:port): an address on this machine needs no permission, anything else does.
Serial ports and the emulator are not network use at all.
"""

from __future__ import annotations

import bpy

LOCAL_HOSTS = {"localhost", "127.0.0.1", "::1", ""}
NETWORK_SCHEMES = ("socket", "rfc2217", "tcp", "tls", "ws", "wss", "ucx")


def host_of(address: str) -> str | None:
    """The host of a network address ("tcp://host:8786", "host:8786", "socket://[::1]:5000"),
    or None for what is not a network address (a serial port, "inproc://")."""
    scheme, found, rest = address.partition("://")
    if not found:
        if address.startswith("/") or address.upper().startswith("COM"):
            return None  # a device path or a Windows serial port
        rest, scheme = address, "tcp"
    if scheme.lower() not in NETWORK_SCHEMES:
        return None
    location = rest.split("/", 1)[0]
    if location.startswith("["):  # IPv6 literal
        return location[1:].split("]", 1)[0].lower()
    return location.rsplit(":", 1)[0].lower() if ":" in location else location.lower()


def is_remote(address: str) -> bool:
    """Whether using `address` reaches another machine."""
    host = host_of(address.strip())
    return host is not None and host not in LOCAL_HOSTS and not host.startswith("127.")


def offline_refusal(address: str) -> str:
    """Why `address` may not be used now ("" when it may): another machine while Blender's
    online access is off."""
    if is_remote(address) and not bpy.app.online_access:
        return (f"{address} is another machine and online access is off: allow it in "
                "Preferences > System > Network")
    return ""
