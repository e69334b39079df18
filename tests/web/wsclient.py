"""A minimal WebSocket client (RFC 6455) over a plain socket, for the live view's tests: it can
send what a browser would never send (malformed frames, floods) and can stop reading (a stuck
viewer). Standard library only."""
import base64
import json
import os
import socket
import struct


class Closed(Exception):
    def __init__(self, code, reason):
        super().__init__(f"closed {code}: {reason}")
        self.code, self.reason = code, reason


class WsClient:
    def __init__(self, host, port, path="/ws", timeout=10.0, rcvbuf=None, auto_ack=True):
        self.auto_ack = auto_ack
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        if rcvbuf:
            self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
        self.sock.settimeout(timeout)
        self.sock.connect((host, port))
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall((f"GET {path} HTTP/1.1\r\nHost: {host}:{port}\r\nUpgrade: websocket\r\n"
                           f"Connection: Upgrade\r\nSec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(1)
            if not chunk:
                raise ConnectionError(f"the server closed during the handshake: {head!r}")
            head += chunk
        self.status = int(head.split(b" ", 2)[1])
        if self.status != 101:
            raise ConnectionError(f"handshake refused: {head.decode(errors='replace').splitlines()[0]}")
        self.buf = b""

    def send_frame(self, opcode, payload, fin=True):
        b0 = (0x80 if fin else 0) | opcode
        mask = os.urandom(4)
        n = len(payload)
        if n < 126:
            head = struct.pack("!BB", b0, 0x80 | n)
        elif n < 65536:
            head = struct.pack("!BBH", b0, 0x80 | 126, n)
        else:
            head = struct.pack("!BBQ", b0, 0x80 | 127, n)
        masked = bytes(c ^ mask[i % 4] for i, c in enumerate(payload))
        self.sock.sendall(head + mask + masked)

    def send_json(self, obj):
        self.send_frame(0x1, json.dumps(obj).encode())

    def _read(self, n):
        while len(self.buf) < n:
            chunk = self.sock.recv(65536)
            if not chunk:
                raise Closed(1006, "connection dropped")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def recv(self):
        """(opcode, payload) of the next message; raises Closed on a close frame."""
        b0, b1 = self._read(2)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack("!H", self._read(2))[0]
        elif n == 127:
            n = struct.unpack("!Q", self._read(8))[0]
        payload = self._read(n)
        opcode = b0 & 0x0F
        if opcode == 0x8:
            code = struct.unpack("!H", payload[:2])[0] if len(payload) >= 2 else 1005
            raise Closed(code, payload[2:].decode(errors="replace"))
        if opcode == 0x9:
            self.send_frame(0xA, payload)
            return self.recv()
        if opcode == 0x2 and self.auto_ack:
            # As a page does once it has drawn a frame: the server sends at most two unacknowledged.
            self.send_frame(0x1, b'{"type":"ack"}')
        return opcode, payload

    def recv_text(self):
        while True:
            op, p = self.recv()
            if op == 0x1:
                return json.loads(p)

    def recv_frame(self):
        """(info, image bytes) of the next frame message, skipping texts."""
        while True:
            op, p = self.recv()
            if op == 0x2:
                n = struct.unpack("<I", p[:4])[0]
                return json.loads(p[4:4 + n]), p[4 + n:]

    def close(self):
        try:
            self.sock.close()
        except OSError:
            pass
