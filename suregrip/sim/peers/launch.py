"""`labrun peer NAME...`: start peers at fixed, documented addresses so rigs/bench-*.yaml work unchanged.

Serial peers appear as links in one folder (default /tmp/suregrip/<name>), the Modbus TCP peer on
127.0.0.1:<tcp_port>. Their gauges pull like a person does: each zero starts a pull that peaks and
lets go; the Dynamixel peer's gripper (id 1) stalls on a hold part-way through closing, and ids 2-4
are the joints of rigs/bench-limb.yaml's leg.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from suregrip.errors import InputError
from suregrip.sim.peers.load import PullCycle

#: where the Dynamixel peer's gripper meets the hold (rigs/bench-*.yaml close towards 3072)
OBSTACLE_POSITION = 2900


def _mark10(folder: Path, tcp_port: int, seed: int):
    from suregrip.sim.peers.mark10 import Mark10Peer

    return Mark10Peer(load=PullCycle(seed=seed), directory=folder)


def _imada(folder: Path, tcp_port: int, seed: int):
    from suregrip.sim.peers.imada import ImadaPeer

    return ImadaPeer("dst", load=PullCycle(seed=seed), directory=folder)


def _imada_zt(folder: Path, tcp_port: int, seed: int):
    from suregrip.sim.peers.imada import ImadaPeer

    return ImadaPeer("zt", load=PullCycle(seed=seed), directory=folder)


def _dynamixel(folder: Path, tcp_port: int, seed: int):
    from suregrip.sim.peers.dynamixel import DynamixelPeer

    # id 1 the gripper (rigs/bench-*.yaml), ids 2-4 the leg of rigs/bench-limb.yaml, all on one bus
    servos = {1: "XL330-M288", 2: "XM430-W350", 3: "XM430-W350", 4: "XM430-W350"}
    return DynamixelPeer(servos, obstacle_position={1: OBSTACLE_POSITION}, directory=folder)


def _modbus_tcp(folder: Path, tcp_port: int, seed: int):
    from suregrip.sim.peers.modbus import ModbusPeer

    return ModbusPeer("tcp", load=PullCycle(seed=seed), tcp_port=tcp_port)


def _modbus_rtu(folder: Path, tcp_port: int, seed: int):
    from suregrip.sim.peers.modbus import ModbusPeer

    return ModbusPeer("rtu", load=PullCycle(seed=seed), directory=folder)


PEERS: dict[str, Callable] = {
    "mark10": _mark10, "imada": _imada, "imada-zt": _imada_zt, "dynamixel": _dynamixel,
    "modbus-tcp": _modbus_tcp, "modbus-rtu": _modbus_rtu,
}


def start_peers(names: list[str], folder: Path, tcp_port: int = 5020, seed: int = 0) -> list[tuple[str, object, str]]:
    """Start each named peer; (name, peer, where the driver connects). Stops those started if one fails."""
    unknown = [n for n in names if n not in PEERS]
    if unknown or not names:
        raise InputError(f"peer {', '.join(unknown) or '(none)'}: choose from {', '.join(PEERS)}")
    folder.mkdir(parents=True, exist_ok=True)
    running: list[tuple[str, object, str]] = []
    try:
        for i, name in enumerate(dict.fromkeys(names)):
            peer = PEERS[name](folder, tcp_port, seed + i)
            try:
                peer.start()
            except (OSError, RuntimeError) as exc:
                peer.stop()
                where = f"127.0.0.1:{tcp_port}" if name == "modbus-tcp" else str(folder / name)
                raise InputError(f"peer {name}: cannot listen on {where} ({exc}); is another peer running there? "
                                 "Stop it, or choose another --tcp-port / --dir") from None
            running.append((name, peer, str(peer.port)))
    except BaseException:
        for _, peer, _ in running:
            peer.stop()
        raise
    return running
