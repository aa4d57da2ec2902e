"""The Unitree wire codecs that run 500 times a second on both sides of the DDS link."""
from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("unitree_sdk2py")

from talk2escape.robot.unitree_wire import (LOW_STATE_WIRE, LowCmdEncoder, LowStateEncoder,  # noqa: E402
                                            decode_lowstate)


def _encode(enc: LowStateEncoder, i: int) -> np.ndarray:
    return enc.encode(q=np.full(12, 1e-3 * i), dq=np.zeros(12), tau_est=np.zeros(12),
                      quaternion=np.array([1.0, 0.0, 0.0, 0.0]), gyroscope=np.zeros(3),
                      accelerometer=np.array([0.0, 0.0, 9.81]), foot_force=np.full(4, 40.0), tick=i,
                      motor_temperature=np.full(12, 30.0), wireless_remote=np.zeros(40, np.uint8))


def test_a_state_round_trips_and_its_crc_is_the_sdks():
    from unitree_sdk2py.idl.unitree_go.msg.dds_ import LowState_
    from unitree_sdk2py.utils.crc import CRC

    enc = LowStateEncoder()
    data = bytes(_encode(enc, 1234))
    d = decode_lowstate(LOW_STATE_WIRE.from_bytes(data))
    assert d.crc_ok and d.tick == 1234
    np.testing.assert_allclose(d.q, 1.234, atol=1e-6)
    msg = LowState_.deserialize(data)  # the SDK's own type and CRC routine agree with ours
    assert CRC().Crc(msg) == msg.crc


_GARBAGE_PROBE = """
import gc, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from tests.test_wire import _encode
from talk2escape.robot.unitree_wire import LOW_STATE_WIRE, LowCmdEncoder, LowStateEncoder, decode_lowstate
enc, cmd = LowStateEncoder(), LowCmdEncoder()
def one(i):
    decode_lowstate(LOW_STATE_WIRE.from_bytes(bytes(_encode(enc, i))))
    cmd.encode(np.zeros(12), np.zeros(12), np.full(12, 30.0), np.ones(12), np.zeros(12))
one(0)  # one-off imports and caches happen here, not below
gc.collect()
gc.disable()
gc.set_debug(gc.DEBUG_SAVEALL)
for i in range(500):
    one(i)
gc.collect()
print(len(gc.garbage), [type(o).__name__ for o in gc.garbage[:5]])
"""


def test_encoding_and_decoding_leave_no_garbage_for_the_collector():
    # a reference cycle per message is 500 cycles a second: the collector then frees them in one
    # pause of tens of milliseconds, longer than the controller's 50 ms stale-state limit allows.
    # Counted in a fresh interpreter: in the full suite, other tests' libraries leave cycles of their own.
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    r = subprocess.run([sys.executable, "-c", _GARBAGE_PROBE, str(root)], capture_output=True, text=True,
                       timeout=120, cwd=root)
    assert r.returncode == 0, r.stderr[-2000:]
    n, _, kinds = r.stdout.strip().partition(" ")
    assert int(n) == 0, f"{n} objects in reference cycles over 500 messages, e.g. {kinds}"
