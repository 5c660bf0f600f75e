#!/usr/bin/env python3
"""MAVSDK's vehicle side (PyPI mavsdk, its server component as an autopilot)
as a second, independent MAVLink peer: it answers DO_SET_MODE and arming
through ActionServer, publishes LOCAL_POSITION_NED through TelemetryServer,
and counts the SET_POSITION_TARGET_LOCAL_NED it receives. Prints JSON.

usage: mavsdk_vehicle.py URL DURATION_S      (URL as MAVSDK takes it: udpin://127.0.0.1:PORT)
"""
import json
import sys
import threading
import time

from mavsdk.component_type import ComponentType
from mavsdk.mavsdk import Configuration, Mavsdk
from mavsdk.plugins.action_server.action_server import ActionServer, AllowableFlightModes, FlightMode
from mavsdk.plugins.mavlink_direct_server.mavlink_direct_server import MavlinkDirectServer
from mavsdk.plugins.telemetry_server.telemetry_server import (
    PositionNed, PositionVelocityNed, TelemetryServer, VelocityNed)

url, duration = sys.argv[1], float(sys.argv[2])
m = Mavsdk(Configuration.create_with_component_type(ComponentType.AUTOPILOT))
m.add_any_connection(url)
sc = m.server_component()
action = ActionServer(sc)
telemetry = TelemetryServer(sc)
direct = MavlinkDirectServer(sc)

lock = threading.Lock()
state = {"modes": [], "armed": False, "setpoints": [], "last": None}
action.set_allowable_flight_modes(AllowableFlightModes(
    can_auto_mode=True, can_guided_mode=True, can_stabilize_mode=True, can_auto_rtl_mode=True,
    can_auto_takeoff_mode=True, can_auto_land_mode=True, can_auto_loiter_mode=True))
action.set_armable(True, True)
action.set_disarmable(True, True)


def on_mode(result, mode, _ud):
    with lock:
        state["modes"].append(int(mode))
    action.set_flight_mode(mode)


def on_arm(result, arm, _ud):
    with lock:
        state["armed"] = bool(arm.arm)
    action.set_armed_state(bool(arm.arm))


def on_setpoint(msg, _ud):
    with lock:
        state["setpoints"].append(time.time())
        state["last"] = json.loads(msg.fields_json)


action.subscribe_flight_mode_change(on_mode)
action.subscribe_arm_disarm(on_arm)
direct.subscribe_message("SET_POSITION_TARGET_LOCAL_NED", on_setpoint)

t0 = time.time()
while time.time() - t0 < duration:
    telemetry.publish_position_velocity_ned(PositionVelocityNed(
        PositionNed(4.0, 3.0, -5.0), VelocityNed(0.0, 0.0, 0.0)))
    time.sleep(0.05)

with lock:
    sp = state["setpoints"]
    win = sp[len(sp) // 2:]
    rate = (len(win) - 1) / (win[-1] - win[0]) if len(win) > 2 else 0.0
    print(json.dumps({
        "modes": state["modes"],
        "offboard_requested": int(FlightMode.OFFBOARD) in state["modes"],
        "armed": state["armed"],
        "setpoints": len(sp),
        "rate_hz": rate,
        "last_setpoint": state["last"],
    }))
