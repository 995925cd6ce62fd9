"""A lost link that comes back: the pilot is asked to continue or land (app/reconnect.py), over
the SITL's drop-link fault; with no terminal the answer is land, said in one line."""

from __future__ import annotations

import asyncio
import io
import socket

import pytest

from orbitscan.app.reconnect import LinkRecovery, ask_on_terminal
from orbitscan.sitl import Sitl, SitlParams
from orbitscan.sitl.params import Fault
from orbitscan.vehicles.mavlink import LinkLostError, MavlinkVehicle


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_without_a_terminal_the_answer_is_land_and_said() -> None:
    out = io.StringIO()
    assert (
        asyncio.run(ask_on_terminal("the link is back", stdin=io.StringIO("c\n"), out=out)) is False
    )
    assert "no terminal to ask: landing" in out.getvalue()


def test_on_a_terminal_only_continue_continues() -> None:
    for typed, expected in (("c\n", True), ("continue\n", True), ("\n", False), ("x\n", False)):
        out = io.StringIO()
        assert asyncio.run(ask_on_terminal("back", stdin=Terminal(typed), out=out)) is expected
        assert "[c]ontinue the mission or [l]and?" in out.getvalue()


def test_a_link_back_after_a_drop_continues_then_lands_as_chosen() -> None:
    # two drops of 3 s, at 12 s and 26 s after arming: the first answered continue, the second land
    drops = (
        Fault(kind="drop-link", at_s=12.0, duration_s=3.0),
        Fault(kind="drop-link", at_s=26.0, duration_s=3.0),
    )
    params = SitlParams(port=free_udp_port(), camera=False, faults=drops)
    with Sitl(params=params) as s:
        asked: list[str] = []

        async def decide(what: str) -> bool:
            asked.append(what)
            return len(asked) == 1

        async def go() -> None:
            v = await MavlinkVehicle.connect(f"udpin://127.0.0.1:{params.port}")
            try:
                r = LinkRecovery(v, decide, wait_s=30.0)
                await r.takeoff(2.0)
                modes_after_continuing: set[str] = set()
                with pytest.raises(LinkLostError, match="is back after .* landing, as chosen"):
                    for _ in range(1000):
                        await r.set_velocity(0.3, 0.0, 0.0, 0.2)
                        await r.sleep(0.1)
                        if r.recoveries == 1:
                            modes_after_continuing.add(s.mode)
                assert len(asked) == 2 and r.recoveries == 1
                assert "OFFBOARD" in modes_after_continuing  # the orbit went on after the first
                assert not v._streaming  # nothing goes out while the pilot is asked
                await r.hold()
                await r.land()
                assert not (await v.telemetry()).armed
            finally:
                await v.close()

        asyncio.run(asyncio.wait_for(go(), 150.0))
