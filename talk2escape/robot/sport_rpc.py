"""Unitree's sport API served with Unitree SDK2's own RPC server classes.

The handlers only queue the request (``enqueue(name, fn, parameters)``); the control thread runs
``fn`` at the start of its next tick, so the controller is touched by one thread only. Used by the
simulator bridge (service ``sport``, as on the Go2) and by the deployment's low-level controller
process (service ``t2e_sport``, beside the robot's own).
"""

from __future__ import annotations

import json
from typing import Callable

SPORT_API_VERSION = "1.0.0.1"
# sport API ids (Unitree SDK2, go2/sport/sport_api.py)
API_DAMP, API_BALANCESTAND, API_STOPMOVE, API_STANDUP, API_STANDDOWN = 1001, 1002, 1003, 1004, 1005
API_RECOVERYSTAND, API_EULER, API_MOVE, API_SPEEDLEVEL = 1006, 1007, 1008, 1015
LOCAL_SPORT_SERVICE = "t2e_sport"  # the deployment's own MPC controller, beside the Go2's "sport"


def start_sport_server(name: str, service: Callable[[], object], enqueue: Callable[[str, Callable, dict], None],
                       robot_time: Callable[[], float], joint_q: Callable[[], object], calls: dict):
    """Serve the sport API of ``service()`` (a :class:`~talk2escape.control.sport_service.SportService`)."""
    from unitree_sdk2py.rpc.server import Server

    def queued(api: str, fn: Callable[[dict], None]):
        def handler(parameter: str):
            try:
                p = json.loads(parameter) if parameter else {}
            except json.JSONDecodeError:
                return 3, ""  # bad parameter
            calls[api] = calls.get(api, 0) + 1
            enqueue(api, fn, p)
            return 0, ""
        return handler

    def f(p: dict, key: str) -> float:
        return float(p.get(key, 0.0))

    class SportServer(Server):
        def __init__(self):
            super().__init__(name)

        def Init(self):
            self._SetApiVersion(SPORT_API_VERSION)
            t = robot_time
            reg = [
                (API_DAMP, "Damp", lambda p: service().damp(t())),
                (API_BALANCESTAND, "BalanceStand", lambda p: service().balance_stand(t())),
                (API_STOPMOVE, "StopMove", lambda p: service().stop_move(t())),
                (API_STANDUP, "StandUp", lambda p: service().stand_up(t())),
                (API_STANDDOWN, "StandDown", lambda p: service().stand_down(t(), joint_q())),
                (API_RECOVERYSTAND, "RecoveryStand", lambda p: service().recovery_stand(t())),
                (API_EULER, "Euler", lambda p: service().euler(f(p, "x"), f(p, "y"), f(p, "z"))),
                (API_MOVE, "Move", lambda p: service().move(t(), f(p, "x"), f(p, "y"), f(p, "z"))),
                (API_SPEEDLEVEL, "SpeedLevel", lambda p: service().speed_level(int(p.get("data", 0)))),
            ]
            for api_id, api, fn in reg:
                self._RegistHandler(api_id, queued(api, fn), False)

    server = SportServer()
    server.Init()
    server.Start()
    return server


def sport_client(name: str = "sport", timeout_s: float = 3.0):
    """Unitree's SportClient, for the robot's service (``sport``) or the deployment's own (``t2e_sport``)."""
    from unitree_sdk2py.go2.sport.sport_client import SportClient
    from unitree_sdk2py.rpc.client import Client

    class NamedSportClient(SportClient):
        def __init__(self):
            Client.__init__(self, name, False)

    sc = NamedSportClient() if name != "sport" else SportClient()
    sc.SetTimeout(timeout_s)
    sc.Init()
    return sc
