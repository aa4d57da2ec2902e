"""A Dynamixel XM430 on a pseudo-terminal, speaking Protocol 2.0, for testing the real driver.

The driver under test opens ``emulator.port`` (a /dev/pts/N path) with pyserial exactly as it opens
a U2D2's /dev/ttyUSB0, and talks to it through ``dynamixel_sdk``. The emulator answers PING, READ
and WRITE for its own id (other ids get no reply, like an empty bus), keeps a 256-byte control
table, refuses an EEPROM write while torque is on (access error, as the servo does), and moves the
present position toward the goal at the profile velocity while torque is on.
"""

from __future__ import annotations

import os
import select
import threading
import time
import tty

from dynamixel_sdk import Protocol2PacketHandler

INST_PING, INST_READ, INST_WRITE, INST_STATUS = 0x01, 0x02, 0x03, 0x55
ERR_ACCESS = 0x07
MODEL_XM430_W350 = 1020
TICK_RATE_PER_UNIT = 0.229 / 60 * 4096  # ticks/s per profile-velocity unit


class EmulatedXM430:
    def __init__(self, servo_id: int = 1, position_ticks: int = 2048):
        self.servo_id = servo_id
        self.table = bytearray(256)
        self._set(0, 2, MODEL_XM430_W350)
        self._set(11, 1, 3)  # operating mode: position
        self._set(112, 4, 0)  # profile velocity 0 = as fast as it can
        self._set(132, 4, position_ticks)
        self._set(116, 4, position_ticks)
        self._pos = float(position_ticks)
        self._last = time.monotonic()
        self.writes: list[tuple[int, bytes]] = []
        self._proto = Protocol2PacketHandler()
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.port = os.ttyname(slave)
        self._slave = slave
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    # ---- control table ------------------------------------------------------------------------
    def _set(self, addr: int, size: int, value: int) -> None:
        self.table[addr:addr + size] = (int(value) & ((1 << (8 * size)) - 1)).to_bytes(size, "little")

    def get(self, addr: int, size: int, signed: bool = False) -> int:
        return int.from_bytes(self.table[addr:addr + size], "little", signed=signed)

    def _advance(self) -> None:
        now = time.monotonic()
        dt, self._last = now - self._last, now
        if not self.get(64, 1):
            self._set(128, 4, 0)
            return
        goal = self.get(116, 4, signed=True)
        units = self.get(112, 4) or 1000
        step = units * TICK_RATE_PER_UNIT * dt
        err = goal - self._pos
        move = max(-step, min(step, err))
        self._pos += move
        self._set(132, 4, round(self._pos))
        self._set(128, 4, round(units * (1 if move > 0 else -1)) if abs(err) > 0.5 else 0)
        self._set(126, 2, 40 if abs(err) > 0.5 else 3)

    # ---- protocol -----------------------------------------------------------------------------
    def _serve(self) -> None:
        buf = bytearray()
        while not self._stop.is_set():
            r, _, _ = select.select([self.master], [], [], 0.05)
            if not r:
                continue
            try:
                buf += os.read(self.master, 1024)
            except OSError:
                return
            while True:
                start = buf.find(b"\xff\xff\xfd\x00")
                if start < 0 or len(buf) - start < 7:
                    break
                del buf[:start]
                length = buf[5] | (buf[6] << 8)
                if len(buf) < 7 + length:
                    break
                packet = list(buf[:7 + length])
                del buf[:7 + length]
                crc = self._proto.updateCRC(0, packet, len(packet) - 2)
                if crc != (packet[-2] | (packet[-1] << 8)):
                    continue
                packet = self._proto.removeStuffing(packet)
                self._handle(packet)

    def _handle(self, p: list[int]) -> None:
        sid, inst = p[4], p[7]
        if sid != self.servo_id:
            return
        n = (p[5] | (p[6] << 8)) - 3
        params = bytes(p[8:8 + n])
        self._advance()
        if inst == INST_PING:
            self._reply(0, [MODEL_XM430_W350 & 0xFF, MODEL_XM430_W350 >> 8, 52])
        elif inst == INST_READ:
            addr, size = params[0] | (params[1] << 8), params[2] | (params[3] << 8)
            self._reply(0, list(self.table[addr:addr + size]))
        elif inst == INST_WRITE:
            addr, data = params[0] | (params[1] << 8), params[2:]
            if addr < 64 and self.get(64, 1):  # EEPROM area is locked while torque is on
                self._reply(ERR_ACCESS, [])
                return
            self.table[addr:addr + len(data)] = data
            self.writes.append((addr, bytes(data)))
            self._reply(0, [])

    def _reply(self, error: int, params: list[int]) -> None:
        length = len(params) + 4
        pkt = [0xFF, 0xFF, 0xFD, 0x00, self.servo_id, length & 0xFF, length >> 8, INST_STATUS, error] + params + [0, 0]
        pkt = self._proto.addStuffing(pkt)
        crc = self._proto.updateCRC(0, pkt, len(pkt) - 2)
        pkt[-2:] = [crc & 0xFF, crc >> 8]
        os.write(self.master, bytes(pkt))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)
        os.close(self.master)
        os.close(self._slave)


def spawn(servo_id: int = 1):
    """The emulator in its own process (so a busy DDS process cannot starve it of the GIL past the
    SDK's packet timeout): returns (process, port). Closing the process's stdin stops it."""
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, __file__, str(servo_id)], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True)
    return proc, proc.stdout.readline().strip()


if __name__ == "__main__":
    import sys

    emu = EmulatedXM430(servo_id=int(sys.argv[1]))
    print(emu.port, flush=True)
    sys.stdin.read()  # until the parent closes our stdin (or dies)
    emu.close()
