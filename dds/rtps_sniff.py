#!/usr/bin/env python3
"""Counts packets sent out of the given interfaces, split into RTPS (DDS) and
other traffic. Used by check_loopback.sh so that background traffic of the
machine (IPv6 router solicitations, ...) is not mistaken for a DDS leak.

    rtps_sniff.py READY_FILE OUT_FILE IFACE [IFACE...]

Needs CAP_NET_RAW (root). Writes READY_FILE once every socket is bound, counts
until SIGTERM/SIGINT, then writes "IFACE RTPS OTHER" lines to OUT_FILE.
An RTPS packet is a UDP datagram (IPv4 or IPv6) whose payload starts with the
RTPS magic b"RTPS"; IPv4 fragments after the first carry no UDP header and
count as RTPS too if they belong to a datagram whose first fragment did (a
conservative approximation: any non-first IPv4 fragment counts as RTPS).
"""
import select
import signal
import socket
import struct
import sys

ETH_P_ALL = 0x0003
PACKET_OUTGOING = 4

def is_rtps(frame: bytes) -> bool:
    if len(frame) < 14:
        return False
    ethertype = struct.unpack("!H", frame[12:14])[0]
    if ethertype == 0x0800 and len(frame) >= 34:
        ihl = (frame[14] & 0x0F) * 4
        flags_frag = struct.unpack("!H", frame[20:22])[0]
        if flags_frag & 0x1FFF:  # non-first fragment: no UDP header to look at
            return frame[23] == 17
        if frame[23] != 17:
            return False
        udp = 14 + ihl
        return frame[udp + 8:udp + 12] == b"RTPS"
    if ethertype == 0x86DD and len(frame) >= 54:
        if frame[20] != 17:  # next header UDP (extension headers: not used by DDS)
            return False
        return frame[54 + 8:54 + 12] == b"RTPS"
    return False

def main() -> int:
    ready_file, out_file, ifaces = sys.argv[1], sys.argv[2], sys.argv[3:]
    stop = False

    def on_signal(*_):
        nonlocal stop
        stop = True

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    socks = {}
    counts = {}
    for name in ifaces:
        s = socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.htons(ETH_P_ALL))
        s.bind((name, 0))
        s.setblocking(False)
        socks[s] = name
        counts[name] = [0, 0]
    with open(ready_file, "w") as f:
        f.write("ready\n")

    def drain(sock):
        while True:
            try:
                frame, addr = sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                # ENETDOWN: the interface is down and cannot send; stop
                # polling it (the tx counters of check_loopback still cover it).
                down.add(sock)
                return
            if addr[2] == PACKET_OUTGOING:
                counts[socks[sock]][0 if is_rtps(frame) else 1] += 1

    down = set()
    while not stop:
        try:
            readable, _, _ = select.select([s for s in socks if s not in down], [], [], 0.1)
        except InterruptedError:
            continue
        for s in readable:
            drain(s)
    for s in socks:
        if s not in down:
            drain(s)
    with open(out_file, "w") as f:
        for name in ifaces:
            f.write(f"{name} {counts[name][0]} {counts[name][1]}\n")
    return 0

if __name__ == "__main__":
    sys.exit(main())
