"""Two-process flights with faults in between, for the reliability tests and benchmark.

``plant-sitl`` and ``offboard`` run as separate processes on free loopback ports, optionally
with a :class:`tools.linkproxy.LinkProxy` on the offboard link, and a ``during`` callback runs
in a thread while they fly (to send hostile traffic, cut the link or kill a process). Both
processes are always stopped and reaped.
"""

from __future__ import annotations

import contextlib
import subprocess
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from tools.demo import LoopbackRun, read_csv
from tools.linkproxy import LinkFaults, LinkProxy
from tools.netutil import free_udp_ports, python_module_command, stop_process


@dataclass
class FlightPorts:
    """Loopback ports of one flight: the plant's offboard-link and ground-link binds, where the
    offboard listens, and where the plant pushes ground-station traffic."""

    plant: int
    offboard: int
    plant_gcs: int
    gcs: int


@dataclass
class Flight:
    """What a ``during`` callback may use: ports, the proxy (or None), the two processes."""

    ports: FlightPorts
    proxy: LinkProxy | None
    plant: subprocess.Popen
    offboard: subprocess.Popen
    workdir: Path

    def wait_airborne(self, altitude_m: float, timeout_s: float) -> bool:
        """Wait until the truth log shows the vehicle above ``altitude_m`` (False on timeout)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with contextlib.suppress(FileNotFoundError, ValueError):
                z = read_csv(self.workdir / "truth.csv")["z_m"]
                if z.size and -z[-1] > altitude_m:
                    return True
            if self.offboard.poll() is not None:
                return False
            time.sleep(0.1)
        return False

    def wait_disarmed(self, timeout_s: float) -> bool:
        """Wait until the truth log shows the vehicle disarmed (False on timeout)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with contextlib.suppress(FileNotFoundError, ValueError):
                armed = read_csv(self.workdir / "truth.csv")["armed"]
                if armed.size and armed[-1] == 0:
                    return True
            if self.plant.poll() is not None:
                return False
            time.sleep(0.1)
        return False


def fly_with_faults(
    workdir: str | Path,
    mission: str,
    mission_params: dict[str, float] | None = None,
    plant_args: Sequence[str] = (),
    offboard_args: Sequence[str] = (),
    to_offboard: LinkFaults | None = None,
    to_vehicle: LinkFaults | None = None,
    seed: int = 0,
    during: Callable[[Flight], None] | None = None,
    timeout_s: float = 120.0,
) -> LoopbackRun:
    """Fly ``mission`` in real time; with ``to_offboard``/``to_vehicle`` faults the offboard
    link goes through a seeded proxy. Returns the run's exit codes and files."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    p_plant, p_off, p_gcs_bind, p_gcs, p_proxy = free_udp_ports(5)
    ports = FlightPorts(p_plant, p_off, p_gcs_bind, p_gcs)
    proxy = None
    push = p_off
    if to_offboard is not None or to_vehicle is not None:
        up, down = to_offboard or LinkFaults(), to_vehicle or LinkFaults()
        proxy = LinkProxy(("127.0.0.1", p_proxy), ("127.0.0.1", p_off), up, down, seed)
        proxy.start()
        push = p_proxy
    plant_cmd = python_module_command("plant_sitl", [
        "--mavlink", f"udpin:127.0.0.1:{p_plant}@127.0.0.1:{push}",
        "--mavlink", f"udpin:127.0.0.1:{p_gcs_bind}@127.0.0.1:{p_gcs}",
        "--truth-log", str(workdir / "truth.csv"), "--stats", str(workdir / "plant_stats.json"),
        *plant_args])  # fmt: skip
    params = [f"--param={k}={v}" for k, v in (mission_params or {}).items()]
    off_cmd = python_module_command("offboard", [
        f"--connect=udpin:127.0.0.1:{p_off}", f"--mission={mission}", *params,
        "--log", str(workdir / "flown.csv"), "--tlog", str(workdir / "flight.tlog"),
        *offboard_args])  # fmt: skip
    t0 = time.perf_counter()
    outs = [open(workdir / n, "w") for n in ("plant.out", "offboard.out")]  # noqa: SIM115
    plant = offboard = None
    worker = None
    try:
        plant = subprocess.Popen(plant_cmd, stdout=outs[0], stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL)  # fmt: skip
        offboard = subprocess.Popen(off_cmd, stdout=outs[1], stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL)  # fmt: skip
        if during is not None:
            flight = Flight(ports, proxy, plant, offboard, workdir)
            worker = threading.Thread(target=during, args=(flight,), daemon=True)
            worker.start()
        try:
            offboard_rc = offboard.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            offboard_rc = stop_process(offboard)
        if worker is not None:
            worker.join(timeout=timeout_s)
        if plant.poll() is None:
            time.sleep(0.5)  # let the plant finish a failsafe landing it may be flying
        plant_rc = stop_process(plant)
    finally:
        for proc in (offboard, plant):
            if proc is not None:
                stop_process(proc)
        for f in outs:
            f.close()
        if proxy is not None:
            (workdir / "proxy.txt").write_text(proxy.summary() + "\n")
            proxy.close()
    return LoopbackRun(
        plant_rc, offboard_rc, workdir / "truth.csv", workdir / "flown.csv",
        workdir / "flight.tlog", workdir / "plant.out", workdir / "offboard.out",
        workdir / "plant_stats.json", time.perf_counter() - t0,
        f"udpin:127.0.0.1:{p_gcs}",
    )  # fmt: skip
