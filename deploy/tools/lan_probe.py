#!/usr/bin/env python3
"""TCP probes for the test LAN (deploy/testlan.sh check): a round-trip time and a throughput.

  lan_probe.py serve ADDR PORT              # echo 1-byte pings; count a bulk transfer, then ack
  lan_probe.py rtt ADDR PORT [N]            # median of N 1-byte TCP round trips, ms
  lan_probe.py rate ADDR PORT [MB]          # MB (10^6 bytes) sent, acked: Mbit/s

TCP, not ping: ping stamps a reply when it reaches the interface, before the ingress hold of
nfq_delay, so it shows only the far side's delay.
"""
import socket
import statistics
import sys
import time


def serve(addr, port):
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind((addr, port))
    s.listen(4)
    while True:
        c, _ = s.accept()
        c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        kind = c.recv(1)
        if kind == b"p":  # pings: echo each byte until the peer closes
            while True:
                b = c.recv(1)
                if not b:
                    break
                c.sendall(b)
        elif kind == b"b":  # bulk: 8-byte length, then that many bytes, then a 1-byte ack
            want = int.from_bytes(c.recv(8, socket.MSG_WAITALL), "big")
            got = 0
            while got < want:
                chunk = c.recv(1 << 20)
                if not chunk:
                    break
                got += len(chunk)
            c.sendall(b"k")
        c.close()


def connect(addr, port):
    for _ in range(50):
        try:
            c = socket.create_connection((addr, port), timeout=30)
            c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            return c
        except ConnectionRefusedError:
            time.sleep(0.1)
    raise SystemExit(f"lan_probe.py: no server at {addr}:{port}")


def main():
    what, addr, port = sys.argv[1], sys.argv[2], int(sys.argv[3])
    if what == "serve":
        serve(addr, port)
    elif what == "rtt":
        n = int(sys.argv[4]) if len(sys.argv) > 4 else 20
        c = connect(addr, port)
        c.sendall(b"p")
        rtts = []
        for _ in range(n):
            t = time.perf_counter()
            c.sendall(b"x")
            c.recv(1)
            rtts.append((time.perf_counter() - t) * 1000)
        c.close()
        print(f"rtt {statistics.median(rtts):.2f} ms (median of {n}; min {min(rtts):.2f}, max {max(rtts):.2f})")
    elif what == "rate":
        mb = float(sys.argv[4]) if len(sys.argv) > 4 else 20
        size = int(mb * 1e6)
        c = connect(addr, port)
        block = b"\0" * (1 << 20)
        t = time.perf_counter()
        c.sendall(b"b" + size.to_bytes(8, "big"))
        left = size
        while left > 0:
            n = min(left, len(block))
            c.sendall(block[:n])
            left -= n
        c.recv(1)
        dt = time.perf_counter() - t
        c.close()
        print(f"rate {size * 8 / dt / 1e6:.1f} Mbit/s ({mb:g} MB in {dt:.2f} s)")
    else:
        raise SystemExit(__doc__)


main()
