"""A robot's FCI that only answers libfranka's Connect: the version check of a real Franka.

Run as a script (``python fake_fci.py VERSION``): binds the first free 127.0.7.N:1337,
prints ``listening on 127.0.7.N``, then answers each Connect request the way a Franka
speaking FCI protocol VERSION does when the library's version differs: header (command
0, the request's id, size 15), status 1 (kIncompatibleLibraryVersion), VERSION (uint16),
little-endian and packed, the same in libfranka 0.9 and 0.21. It runs in its own process
because libfranka's connect holds the Python interpreter's lock while it waits.
"""

from __future__ import annotations

import socket
import struct
import sys

INCOMPATIBLE = 1  # Connect::Status::kIncompatibleLibraryVersion


def main() -> int:
    version = int(sys.argv[1])
    server = socket.socket()
    for n in range(2, 250):
        try:
            server.bind((f"127.0.7.{n}", 1337))
            break
        except OSError:
            continue
    server.listen(4)
    print(f"listening on {server.getsockname()[0]}", flush=True)
    while True:
        client, _ = server.accept()
        with client:
            client.settimeout(5.0)
            try:
                header = client.recv(12)
                _, command_id, size = struct.unpack("<III", header)
                client.recv(size - 12)
                body = struct.pack("<BH", INCOMPATIBLE, version)
                client.sendall(struct.pack("<III", 0, command_id, 12 + len(body)) + body)
                client.recv(64)  # until the library closes
            except (OSError, struct.error):
                pass


if __name__ == "__main__":
    sys.exit(main())
