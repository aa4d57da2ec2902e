"""DDS types of the simulator only (never on the real robot): ground truth for benchmarks and tests."""


from dataclasses import dataclass

import cyclonedds.idl as idl
import cyclonedds.idl.annotations as annotate
import cyclonedds.idl.types as types

TOPIC_SIM_TRUTH = "rt/t2e/sim/truth"  # sim only: the true base pose and the bridge's counters
TOPIC_SIM_REMOTE = "rt/t2e/sim/remote"  # sim only: press keys of the wireless controller (LowState.wireless_remote)


@dataclass
@annotate.final
class SimTruth_(idl.IdlStruct, typename="talk2escape.msg.dds_.SimTruth_"):
    sim_time: types.float64
    wall_time: types.float64
    real_time_factor: types.float32
    position: types.array[types.float32, 3]
    rpy: types.array[types.float32, 3]
    lin_vel_world: types.array[types.float32, 3]
    ticks: types.uint64
    overruns: types.uint32
    lowcmd_received: types.uint32
    lowcmd_applied: types.uint32
    crc_dropped: types.uint32
    header_dropped: types.uint32
    sport_active: bool
    sport_mode: types.uint8


@dataclass
@annotate.final
class SimRemote_(idl.IdlStruct, typename="talk2escape.msg.dds_.SimRemote_"):
    wireless_remote: types.array[types.uint8, 40]
