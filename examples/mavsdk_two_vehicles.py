"""Fly the stubs of ``uavsense stub --instances 2`` with MAVSDK: arm, take off, land.

uavsense stub --instances 2 --speedup 5 &
python examples/mavsdk_two_vehicles.py            # or: ... PORT [PORT ...]
"""

import asyncio
import sys

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync


async def fly(port: int) -> str:
    mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
    system = await mavsdk.first_autopilot(timeout_s=10)
    action, telemetry = ActionAsync(system), TelemetryAsync(system)
    async for ok in telemetry.subscribe_health_all_ok():
        if ok:
            break
    await action.arm()
    await action.takeoff()
    async for p in telemetry.subscribe_position():
        if p.relative_altitude_m > 2.3:
            break
    await action.land()
    async for armed in telemetry.subscribe_armed():
        if not armed:
            return f"UAV on {port}: took off to {p.relative_altitude_m:.1f} m and landed"


async def main(ports: list[int]) -> None:
    print("\n".join(await asyncio.gather(*(fly(port) for port in ports))))


asyncio.run(main([int(a) for a in sys.argv[1:]] or [14540, 14541]))
