#!/usr/bin/env python3
"""An offboard computer on pymavlink (an independent MAVLink implementation)
that puts a PX4 through what the team's commander relies on, and prints
one JSON line of what it saw.

usage: gcs_peer.py URL SCENARIO [--key HEX]
  URL: where the vehicle sends (udpin:127.0.0.1:PORT)
  SCENARIO: offboard (rates, OFFBOARD rules, type mask, failsafe at PX4's
            defaults, refused setpoints, disarm in the air) | params (the
            parameter protocol, bytewise; the tethered failsafe) |
            not-ready (arming refused) | signed (signed commands answered,
            unsigned ignored)
"""
import argparse
import json
import os
import struct
import time

os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mav  # noqa: E402

p = argparse.ArgumentParser()
p.add_argument("url")
p.add_argument("scenario")
p.add_argument("--key")
a = p.parse_args()

m = mavutil.mavlink_connection(a.url, source_system=1, source_component=191, dialect="common")
m.mav.srcSystem, m.mav.srcComponent = 1, 191
if a.key:
    m.setup_signing(bytes.fromhex(a.key), sign_outgoing=True)

out = {}
state = {"mode": None, "armed": None, "pos": None, "counts": {}, "acks": []}
POSITION_ONLY = 3576
OFFBOARD = (1, 6, 0)


def pump(seconds, each=None):
    """Reads for `seconds`, keeping the latest of everything."""
    end = time.time() + seconds
    while time.time() < end:
        if each:
            each()
        msg = m.recv_match(blocking=True, timeout=0.01)
        if msg is None:
            continue
        kind = msg.get_type()
        state["counts"][kind] = state["counts"].get(kind, 0) + 1
        if kind == "HEARTBEAT" and msg.get_srcSystem() == 1:
            state["mode"] = msg.custom_mode
            state["armed"] = bool(msg.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED)
            state["autopilot"] = msg.autopilot
            state["type"] = msg.type
        elif kind == "LOCAL_POSITION_NED":
            state["pos"] = (msg.x, msg.y, msg.z)
        elif kind == "COMMAND_ACK":
            state["acks"].append((msg.command, msg.result))
        elif kind == "SYS_STATUS":
            state["battery"] = msg.battery_remaining
        elif kind == "EXTENDED_SYS_STATE":
            state["landed_state"] = msg.landed_state
        elif kind == "GPS_GLOBAL_ORIGIN":
            state["origin"] = (msg.latitude, msg.longitude, msg.altitude)
        elif kind == "PARAM_VALUE":
            state.setdefault("params", []).append(msg)


def command(cmd, *params):
    params = list(params) + [0.0] * (7 - len(params))
    state["acks"] = []
    m.mav.command_long_send(1, 1, cmd, 0, *params)
    pump(0.5)
    acks = [r for (c, r) in state["acks"] if c == cmd]
    return acks[0] if acks else None


def setpoint(target, mask=POSITION_ONLY, frame=mav.MAV_FRAME_LOCAL_NED):
    state["last_setpoint"] = time.time()
    m.mav.set_position_target_local_ned_send(0, 1, 1, frame, mask, *target, 0, 0, 0, 0, 0, 0, 0, 0)


def stream(target, hz, seconds, then=None):
    period = 1.0 / hz
    last = [0.0]

    def each():
        if time.time() - last[0] >= period:
            last[0] = time.time()
            setpoint(target)
    pump(seconds, each)
    return then() if then else None


def wait_mode_change(last, limit_s):
    """Seconds from `last` (the last setpoint) until the mode leaves OFFBOARD."""
    while state["mode"] == (6 << 16) and time.time() - last < limit_s:
        pump(0.05)
    return time.time() - last


def offboard_scenario():
    pump(2.0)
    out["heartbeat"] = {"autopilot": state.get("autopilot"), "type": state.get("type"),
                        "mode": state["mode"], "armed": state["armed"]}
    state["counts"] = {}
    pump(2.0)
    out["rates_hz"] = {k: v / 2.0 for k, v in state["counts"].items()}
    out["battery"] = state.get("battery")
    out["landed_state"] = state.get("landed_state")
    out["request_origin"] = command(mav.MAV_CMD_REQUEST_MESSAGE, 49)
    out["origin"] = state.get("origin")
    out["offboard_without_stream"] = command(mav.MAV_CMD_DO_SET_MODE, *OFFBOARD)
    start = state["pos"]
    target = (start[0], start[1] + 2.0, start[2] - 1.0)
    # A stream that stopped longer ago than COM_OF_LOSS_T (1 s) is no signal.
    stream(target, 10.0, 1.0)
    pump(1.6)
    out["offboard_stale"] = command(mav.MAV_CMD_DO_SET_MODE, *OFFBOARD)
    out["offboard_after_10hz"] = stream(target, 10.0, 1.5, lambda: command(mav.MAV_CMD_DO_SET_MODE, *OFFBOARD))
    stream(target, 10.0, 3.0)
    out["mode_while_streaming"] = state["mode"]
    out["moved_east_m"] = state["pos"][1] - start[1]
    out["moved_up_m"] = start[2] - state["pos"][2]
    # PX4 ignores these: a force setpoint, a body-frame one.
    last = state["last_setpoint"]
    setpoint(target, mask=POSITION_ONLY | 512)
    setpoint(target, frame=mav.MAV_FRAME_BODY_FRD)
    out["arm_while_armed"] = command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    out["disarm_in_the_air"] = command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    out["hold_after_silence_s"] = wait_mode_change(last, 4.0)
    out["mode_after_silence"] = state["mode"]
    # PX4's defaults without RC: Return, which climbs to RTL_RETURN_ALT.
    z0 = state["pos"][2]
    pump(3.0)
    out["rose_m"] = z0 - state["pos"][2]
    # The fallback ends with the signal: OFFBOARD again, unasked.
    out["mode_after_resume"] = stream(target, 10.0, 1.5, lambda: state["mode"])


def read_param(name=None, index=-1):
    state["params"] = []
    m.mav.param_request_read_send(1, 1, (name or "").encode(), index)
    pump(0.5)
    return heard_param(name)


def heard_param(name):
    """The first PARAM_VALUE heard for `name` (any, if None), decoded."""
    got = [p for p in state.get("params", []) if name is None or p.param_id == name]
    if not got:
        return None
    p = got[0]
    value = p.param_value
    if p.param_type == mav.MAV_PARAM_TYPE_INT32:
        value = struct.unpack("<i", struct.pack("<f", value))[0]
    return {"name": p.param_id, "value": value, "type": p.param_type,
            "index": p.param_index, "count": p.param_count}


def int_bits(v):
    """An INT32 value in PARAM_SET's float field, bytewise as PX4 reads it."""
    return struct.unpack("<f", struct.pack("<i", v))[0]


def params_scenario():
    pump(1.5)
    out["by_name"] = read_param("COM_OBL_RC_ACT")
    out["by_index"] = read_param(index=0)
    state["params"] = []
    m.mav.param_request_list_send(1, 1)
    pump(1.0)
    out["listed"] = len({p.param_id for p in state["params"]})
    out["unknown"] = read_param("NO_SUCH_PARAM")
    # The wrong type is ignored, as PX4 does; the right one is echoed.
    state["params"] = []
    m.mav.param_set_send(1, 1, b"NAV_RCL_ACT", 1.0, mav.MAV_PARAM_TYPE_REAL32)
    pump(0.5)
    out["set_wrong_type_answers"] = len(state["params"])
    state["params"] = []
    m.mav.param_set_send(1, 1, b"NAV_RCL_ACT", int_bits(1), mav.MAV_PARAM_TYPE_INT32)
    pump(0.5)
    out["set_echo"] = heard_param("NAV_RCL_ACT")
    out["read_back"] = read_param("NAV_RCL_ACT")
    start = state["pos"]
    target = (start[0], start[1], start[2])
    out["offboard"] = stream(target, 10.0, 1.5, lambda: command(mav.MAV_CMD_DO_SET_MODE, *OFFBOARD))
    stream(target, 10.0, 1.0)
    out["hold_after_silence_s"] = wait_mode_change(state["last_setpoint"], 4.0)
    out["mode_after_silence"] = state["mode"]


def not_ready_scenario():
    pump(1.5)
    out["battery"] = state.get("battery")
    out["force_disarm"] = command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196)
    out["arm_low_battery"] = command(mav.MAV_CMD_COMPONENT_ARM_DISARM, 1)


def signed_scenario():
    pump(1.5)
    out["heard"] = state["mode"] is not None
    out["signed_command"] = command(mav.MAV_CMD_REQUEST_MESSAGE, 49)
    m.mav.signing.sign_outgoing = False
    out["unsigned_command"] = command(mav.MAV_CMD_REQUEST_MESSAGE, 49)


{"offboard": offboard_scenario, "params": params_scenario, "not-ready": not_ready_scenario,
 "signed": signed_scenario}[a.scenario]()
print(json.dumps(out))
