"""Two-process flights with faults in between, for the reliability tests and benchmark.

``plant-sitl`` and ``offboard`` run as separate processes on free loopback ports, optionally
with a :class:`tools.linkproxy.LinkProxy` on the offboard link, and a ``during`` callback runs
in a thread while they fly (to send hostile traffic, cut the link or kill a process). Both
processes are always stopped and reaped. What the callback raises (a failed assertion included)
is raised again by :func:`fly_with_faults` once both are stopped, with the callback's traceback;
a callback still running when the flight is over is an error too.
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
from tools.netutil import START_UP_WAIT_S, free_udp_ports, python_module_command, stop_process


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


class FaultCallbackError(RuntimeError):
    """The ``during`` callback of :func:`fly_with_faults` did not finish."""


def _capturing(during: Callable[[Flight], None], failures: list[BaseException]):
    """``during`` as a thread target that keeps what it raises in ``failures``."""

    def run(flight: Flight) -> None:
        try:
            during(flight)
        except BaseException as exc:  # handed to the caller, which raises it again
            failures.append(exc)

    return run


def _tail(path: Path, lines: int = 12) -> str:
    """The last lines of a process's console output, for an error message."""
    try:
        text = path.read_text(errors="replace").splitlines()[-lines:]
    except OSError:
        return ""
    return f"--- {path.name} (last {len(text)} lines) ---\n" + "".join(f"{t}\n" for t in text)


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
    link goes through a seeded proxy. Returns the run's exit codes and files.

    ``during`` runs in a thread from the start; an exception it raises is re-raised here
    (original traceback, plus a note) after both processes are stopped, and a ``during`` still
    running ``timeout_s`` after the offboard ended raises :class:`FaultCallbackError`."""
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
        f"--heartbeat-timeout={START_UP_WAIT_S:g}", *offboard_args])  # fmt: skip
    t0 = time.perf_counter()
    outs = [open(workdir / n, "w") for n in ("plant.out", "offboard.out")]  # noqa: SIM115
    plant = offboard = None
    worker = None
    failures: list[BaseException] = []
    try:
        plant = subprocess.Popen(plant_cmd, stdout=outs[0], stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL)  # fmt: skip
        offboard = subprocess.Popen(off_cmd, stdout=outs[1], stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL)  # fmt: skip
        if during is not None:
            flight = Flight(ports, proxy, plant, offboard, workdir)
            worker = threading.Thread(target=_capturing(during, failures), args=(flight,),
                                      daemon=True)  # fmt: skip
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
    if failures:  # both processes are stopped and reaped by now
        exc = failures[0]
        where = f"(raised in the during callback {during!r} of fly_with_faults; logs in {workdir})"
        exc.add_note(f"{where}\n{_tail(workdir / 'plant.out')}{_tail(workdir / 'offboard.out')}")
        raise exc.with_traceback(exc.__traceback__)
    if worker is not None and worker.is_alive():
        raise FaultCallbackError(
            f"the during callback {during!r} was still running {timeout_s:g} s after the "
            "offboard ended"
        )
    return LoopbackRun(
        plant_rc, offboard_rc, workdir / "truth.csv", workdir / "flown.csv",
        workdir / "flight.tlog", workdir / "plant.out", workdir / "offboard.out",
        workdir / "plant_stats.json", time.perf_counter() - t0,
        f"udpin:127.0.0.1:{p_gcs}",
    )  # fmt: skip
