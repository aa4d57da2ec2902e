"""Unitree SDK2 only (no talk2escape import): measure rt/lowstate and walk the robot by the sport API."""
import sys, time, json
from unitree_sdk2py.core.channel import ChannelSubscriber, ChannelFactoryInitialize
from unitree_sdk2py.idl.unitree_go.msg.dds_ import LowState_
from unitree_sdk2py.go2.sport.sport_client import SportClient
ChannelFactoryInitialize(int(sys.argv[1]), "lo")
ticks = []
def on_state(msg):
    ticks.append((time.monotonic(), msg.tick))
sub = ChannelSubscriber("rt/lowstate", LowState_); sub.Init(on_state, 10)
time.sleep(2.0)
n0 = len(ticks); time.sleep(2.0); n1 = len(ticks)
print("rate", (n1 - n0) / 2.0, "ticks", ticks[-1][1] if ticks else None)
sc = SportClient(); sc.SetTimeout(3.0); sc.Init()
print("standup", sc.StandUp()); time.sleep(2)
print("balance", sc.BalanceStand()); time.sleep(1)
t0 = time.monotonic()
while time.monotonic() - t0 < 3.0:
    sc.Move(0.4, 0, 0); time.sleep(0.05)
print("stop", sc.StopMove())
