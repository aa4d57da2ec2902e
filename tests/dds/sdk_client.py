"""A Unitree SDK2 client and nothing else (no talk2escape import), as a user's own program would be.

    python sdk_client.py DOMAIN sport      lowstate rate/ticks/CRC, StandUp, BalanceStand, Move, StopMove
    python sdk_client.py DOMAIN lowlevel   CheckMode/StandDown/ReleaseMode, LowCmd stand hold, bad-CRC packets

Prints one JSON object; times are time.monotonic() (the same clock as the bridge's truth topic).
"""
import json
import sys
import time

from unitree_sdk2py.core.channel import ChannelFactoryInitialize, ChannelPublisher, ChannelSubscriber
from unitree_sdk2py.idl.default import unitree_go_msg_dds__LowCmd_
from unitree_sdk2py.idl.unitree_go.msg.dds_ import LowCmd_, LowState_
from unitree_sdk2py.utils.crc import CRC

STAND_Q = [0.0, 0.9, -1.8] * 4  # Unitree order FR, FL, RR, RL x hip, thigh, calf

ChannelFactoryInitialize(int(sys.argv[1]), "lo")
scenario = sys.argv[2]
crc = CRC()
states = []


def on_state(msg: LowState_):
    states.append((time.monotonic(), msg.tick, msg.crc == crc.Crc(msg), [m.q for m in msg.motor_state[:12]]))


sub = ChannelSubscriber("rt/lowstate", LowState_)
sub.Init(on_state, 10)
out = {}
t_end = time.monotonic() + 10.0
while not states and time.monotonic() < t_end:
    time.sleep(0.05)
time.sleep(0.5)

if scenario == "sport":
    from unitree_sdk2py.go2.sport.sport_client import SportClient

    n0, t0 = len(states), time.monotonic()
    time.sleep(2.0)
    window = [s for s in states[n0:]]
    out["lowstate_rate_hz"] = len(window) / (time.monotonic() - t0)
    ticks = [s[1] for s in window]
    out["ticks_increasing"] = all(b > a for a, b in zip(ticks, ticks[1:]))
    diffs = sorted(b - a for a, b in zip(ticks, ticks[1:]))
    out["tick_step_ms_median"] = diffs[len(diffs) // 2] if diffs else None
    out["crc_ok"] = all(s[2] for s in window)
    sc = SportClient()
    sc.SetTimeout(3.0)
    sc.Init()
    out["StandUp"] = sc.StandUp()
    time.sleep(2.0)
    out["BalanceStand"] = sc.BalanceStand()
    time.sleep(1.0)
    out["t_move_start"] = time.monotonic()
    while time.monotonic() - out["t_move_start"] < 3.0:
        sc.Move(0.4, 0.0, 0.0)  # no-reply call, sent continuously as Unitree's examples do
        time.sleep(0.05)
    out["t_move_end"] = time.monotonic()
    out["StopMove"] = sc.StopMove()
    time.sleep(1.5)
    out["t_stopped"] = time.monotonic()
    time.sleep(1.0)
    out["t_stopped_end"] = time.monotonic()

elif scenario == "lowlevel":
    from unitree_sdk2py.comm.motion_switcher.motion_switcher_client import MotionSwitcherClient
    from unitree_sdk2py.go2.sport.sport_client import SportClient

    sc = SportClient()
    sc.SetTimeout(3.0)
    sc.Init()
    msc = MotionSwitcherClient()
    msc.SetTimeout(3.0)
    msc.Init()
    code, result = msc.CheckMode()
    out["mode_before"] = result
    tries = 0
    while result and result.get("name") and tries < 5:  # Unitree's release sequence
        sc.StandDown()
        time.sleep(2.0)
        msc.ReleaseMode()
        time.sleep(0.5)
        code, result = msc.CheckMode()
        tries += 1
    out["mode_after"] = result
    pub = ChannelPublisher("rt/lowcmd", LowCmd_)
    pub.Init()

    def cmd_for(q_target, kp, kd, bad_crc=False):
        cmd = unitree_go_msg_dds__LowCmd_()
        cmd.head = [0xFE, 0xEF]
        cmd.level_flag = 0xFF
        for i in range(20):
            m = cmd.motor_cmd[i]
            if i < 12:
                m.mode, m.q, m.dq, m.kp, m.kd, m.tau = 0x01, q_target[i], 0.0, kp, kd, 0.0
            else:
                m.mode, m.q, m.dq = 0x00, 2.146e9, 16000.0
        cmd.crc = crc.Crc(cmd)
        if bad_crc:
            cmd.crc ^= 0x5A5A5A5A
        return cmd

    q0 = states[-1][3]
    out["t_stand_start"] = time.monotonic()
    duration = 2.0
    while True:  # interpolate from the lying pose to standing, then hold
        s = min(1.0, (time.monotonic() - out["t_stand_start"]) / duration)
        q = [a + (b - a) * s for a, b in zip(q0, STAND_Q)]
        pub.Write(cmd_for(q, 60.0, 3.0))
        time.sleep(0.002)
        if time.monotonic() - out["t_stand_start"] > duration + 2.0:
            break
    out["t_hold"] = time.monotonic()
    # packets with a wrong CRC asking for a crouch: the motor board must ignore them
    crouch = [0.0, 1.4, -2.6] * 4
    good = cmd_for(STAND_Q, 60.0, 3.0)
    t0 = time.monotonic()
    sent_bad = 0
    while time.monotonic() - t0 < 1.5:
        pub.Write(cmd_for(crouch, 60.0, 3.0, bad_crc=True))
        sent_bad += 1
        pub.Write(good)
        time.sleep(0.004)
    out["bad_crc_sent"] = sent_bad
    out["t_bad_end"] = time.monotonic()
    for _ in range(100):
        pub.Write(good)
        time.sleep(0.002)

print(json.dumps(out), flush=True)
