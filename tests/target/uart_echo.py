#!/usr/bin/env python3
"""Drives the UART echo image (firmware/target/uart_echo_main.cpp) under QEMU through the
board's UART0, on QEMU's serial chardev as a Unix socket, with its own encoder and decoder of the
framing (docs/protocol.md, "CAN frames over the UART"), written apart from the C++ one so the two
check each other.

Sends every classic and FD length one frame at a time (each answer awaited), then a burst of
frames written at once (the board's TX ring fills and waits), with line noise and one frame cut
short in between; checks every answer (same frame, identifier + 1) and the counters the image
prints at the end (frames, the one truncated frame, the noise bytes, no overrun).

Usage: uart_echo.py QEMU MACHINE IMAGE.elf
"""
import binascii
import os
import random
import socket
import subprocess
import sys
import tempfile
import time

FD_LENGTHS = [12, 16, 20, 24, 32, 48, 64]
STOP_ID = 0x7FF


def crc16_ccitt_false(data):
    # binascii.crc_hqx is the MSB-first CRC with polynomial 0x1021; init 0xFFFF makes it
    # CRC-16/CCITT-FALSE.
    return binascii.crc_hqx(bytes(data), 0xFFFF)


def cobs_encode(body):
    out = bytearray()
    run = bytearray()
    for b in body:
        if b == 0:
            out.append(len(run) + 1)
            out += run
            run = bytearray()
        else:
            run.append(b)
    out.append(len(run) + 1)
    out += run
    return bytes(out)


def cobs_decode(enc):
    out = bytearray()
    i = 0
    while i < len(enc):
        code = enc[i]
        if code == 0 or i + code > len(enc):
            raise ValueError("code byte %d at %d runs past the frame" % (code, i))
        out += enc[i + 1:i + code]
        i += code
        if i < len(enc) and code != 0xFF:
            out.append(0)
    return bytes(out)


def encode(frame_id, data, fd):
    body = bytes([len(data), frame_id & 0xFF, frame_id >> 8, 1 if fd else 0]) + bytes(data)
    crc = crc16_ccitt_false(body)
    body += bytes([crc & 0xFF, crc >> 8])
    return b"\x00" + cobs_encode(body)


def decode(enc):
    """One frame from the bytes between two markers: (id, data, fd), or None when malformed."""
    try:
        body = cobs_decode(enc)
    except ValueError:
        return None
    if len(body) < 6 or len(body) != 6 + body[0]:
        return None
    if crc16_ccitt_false(body[:-2]) != (body[-2] | body[-1] << 8):
        return None
    return (body[1] | body[2] << 8, bytes(body[4:-2]), (body[3] & 1) == 1)


class Link:
    def __init__(self, sock):
        self.sock = sock
        self.buf = bytearray()

    def frames(self, want, timeout_s):
        """Reads until `want` frames are complete (each ends where the next marker begins, or at
        its announced length)."""
        got = []
        deadline = time.monotonic() + timeout_s
        while len(got) < want:
            # Split off every complete frame in the buffer.
            while True:
                if not self.buf:
                    break
                if self.buf[0] != 0:
                    raise AssertionError("answer does not start with the marker: %r" % self.buf[:8])
                # Frames are at least 8 bytes; the body length is known once the COBS bytes up
                # to the length byte are in: try each possible end.
                end = None
                nxt = self.buf.find(b"\x00", 1)
                limit = nxt if nxt >= 0 else len(self.buf)
                for k in range(8, limit + 1):
                    if decode(bytes(self.buf[1:k])) is not None:
                        end = k
                        break
                if end is None:
                    if nxt >= 0:
                        raise AssertionError("malformed answer: %r" % bytes(self.buf[:nxt]))
                    break
                got.append(decode(bytes(self.buf[1:end])))
                del self.buf[:end]
            if len(got) >= want:
                break
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError("timeout: %d of %d answers" % (len(got), want))
            self.sock.settimeout(left)
            chunk = self.sock.recv(65536)
            if not chunk:
                raise AssertionError("QEMU closed the serial socket")
            self.buf += chunk
        return got


def main():
    qemu, machine, image = sys.argv[1:4]
    rng = random.Random(11)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "uart0.sock")
        out_path = os.path.join(tmp, "qemu.out")
        with open(out_path, "w") as out:
            proc = subprocess.Popen(
                [qemu, "-M", machine, "-nographic", "-monitor", "none",
                 "-serial", "unix:%s,server=on,wait=on" % path,
                 "-semihosting-config", "enable=on,target=native", "-kernel", image],
                stdout=out, stderr=subprocess.STDOUT)
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        for _ in range(200):
            try:
                sock.connect(path)
                break
            except OSError:
                time.sleep(0.05)
        else:
            proc.kill()
            print("uart_echo: cannot connect to QEMU's serial socket")
            return 1
        link = Link(sock)
        failures = []
        timing = []
        sent = 0
        garbage = 0

        def check(frames, answers):
            for (fid, data, fd), got in zip(frames, answers):
                want = ((fid + 1) & 0x7FF, bytes(data), fd)
                if got != want:
                    failures.append("frame %03x len %d fd %d: answer %r" % (fid, len(data), fd, got))

        try:
            # 1. Every length, one at a time.
            frames = []
            for n in range(9):
                frames.append((0x100 + n, bytes(rng.randrange(256) for _ in range(n)), False))
                frames.append((0x200 + n, bytes(rng.randrange(256) for _ in range(n)), True))
            for n in FD_LENGTHS:
                frames.append((0x300 + n, bytes(rng.randrange(256) for _ in range(n)), True))
            frames.append((0x000, bytes(64), True))  # all zeros: every byte stuffed
            # The first answer waits for the board's start too: timed apart.
            for k, f in enumerate(frames):
                t0 = time.monotonic()
                sock.sendall(encode(*f))
                sent += 1
                check([f], link.frames(1, 20.0))
                dt_ms = 1e3 * (time.monotonic() - t0)
                if k == 0:
                    timing.append("first answer (with the board's start): %.1f ms" % dt_ms)
                else:
                    timing.append("round trip, %d payload bytes%s (%d on the wire): %.2f ms" %
                                  (len(f[1]), " FD" if f[2] else "", len(encode(*f)), dt_ms))
            # 2. Line noise (no marker) and a frame cut short; the next frames must still come through.
            noise = bytes(rng.randrange(1, 256) for _ in range(100))
            sock.sendall(noise)
            garbage += len(noise)
            sock.sendall(encode(0x123, bytes(range(1, 33)), True)[:20])
            # 3. A burst: 300 frames written at once (about 8 kB, the board's rings hold 1 kB each
            # way). QEMU hands the board one byte at a time as it reads them and takes each byte it
            # writes at once, so neither ring overflows here (tx_full_waits stays 0).
            burst = []
            for k in range(300):
                fd = rng.random() < 0.5
                n = rng.choice(FD_LENGTHS) if fd else rng.randrange(9)
                burst.append((rng.randrange(0x7FE), bytes(rng.randrange(256) for _ in range(n)), fd))
            t0 = time.monotonic()
            blob = b"".join(encode(*f) for f in burst)
            sock.sendall(blob)
            sent += len(burst)
            check(burst, link.frames(len(burst), 60.0))
            timing.append("a burst of %d frames (%d bytes): %.1f ms until the last answer" %
                          (len(burst), len(blob), 1e3 * (time.monotonic() - t0)))
            # 4. The stop frame, then the image's counters.
            sock.sendall(encode(STOP_ID, b"", False))
            sent += 1
            try:
                proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                failures.append("the image did not exit after the stop frame")
        except (AssertionError, OSError) as e:  # a timeout is an OSError
            failures.append(str(e) or type(e).__name__)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        sock.close()
        with open(out_path) as f:
            text = f.read()
    sys.stdout.write(text)
    counters = {}
    for line in text.splitlines():
        if line.startswith("uart-echo:"):
            for item in line.split()[1:]:
                k, v = item.split("=")
                counters[k] = int(v)
    expect = {"echoed": sent - 1, "frames": sent, "truncated": 1, "garbage_bytes": garbage,
              "bad_length": 0, "bad_fd_length": 0, "bad_header": 0, "overlong": 0, "bad_check": 0,
              "rx_overruns": 0, "tx_overruns": 0, "rx_lost": 0}
    for k, v in expect.items():
        if counters.get(k) != v:
            failures.append("counter %s: %s, expected %d" % (k, counters.get(k), v))
    if proc.returncode != 0 and not failures:
        failures.append("QEMU exit status %d" % proc.returncode)
    if "PASS" not in text.split():
        failures.append("the image did not print PASS")
    for t in timing:
        print("uart_echo: " + t)
    for f in failures:
        print("uart_echo: " + f)
    print("uart_echo: %d frames sent, %d answers checked, %s" %
          (sent, sent - 1, "PASS" if not failures else "FAIL"))
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
