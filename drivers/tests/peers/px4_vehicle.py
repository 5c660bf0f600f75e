#!/usr/bin/env python3
"""A PX4-like vehicle on pymavlink (an independent MAVLink implementation):
a point mass that follows SET_POSITION_TARGET_LOCAL_NED in OFFBOARD and, like
PX4 main, refuses OFFBOARD without a setpoint within COM_OF_LOSS_T. It has
PX4's parameters for offboard loss (PARAM_REQUEST_READ, PARAM_SET answered
by PARAM_VALUE, INT32 bytewise in the float field; a set of the wrong type
ignored) at PX4's defaults. Prints one JSON line when done.

usage: px4_vehicle.py URL DURATION_S [--key HEX] [--require-signing]
       [--silent-at S [--silent-for S]] [--posctl-at S] [--battery PCT]
       [--position-hz HZ [--interval-from S]] [--reboot-after-silence]
       [--geoid M]

Like PX4 without RC (failsafe.cpp, checkModeFallback), OFFBOARD without a
setpoint for COM_OF_LOSS_T falls back to NAV_RCL_ACT's mode (PX4's default
2: AUTO_RTL; 1: AUTO_LOITER), and back to OFFBOARD with the next setpoint. With --position-hz it streams LOCAL_POSITION_NED at
that rate (PX4's normal mode: 1 Hz) until MAV_CMD_SET_MESSAGE_INTERVAL asks
for another; requests before --interval-from go unanswered, as if lost.
With --reboot-after-silence it comes back from its silence as a rebooted
PX4 does: disarmed, its streams at their defaults again, its time since boot
from 0. It answers TIMESYNC requests (tc1 0) with its boot time in ns and the
request's ts1, as PX4's mavlink_timesync.cpp does.

Altitudes as PX4 gives them (EKF2 takes the receiver's altitude_msl_m): its
EKF origin, on the water at LAT0, LON0, answers MAV_CMD_REQUEST_MESSAGE
for GPS_GLOBAL_ORIGIN with an altitude above mean sea level, and GPS_RAW_INT
at 1 Hz carries alt (mean sea level) and alt_ellipsoid, the geoid --geoid m
above the WGS-84 ellipsoid (the water at ellipsoid height 0).
"""
import argparse
import json
import os
import struct
import time

os.environ["MAVLINK20"] = "1"  # MAVLink 2 (and so signing), as PX4 speaks
from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mav

p = argparse.ArgumentParser()
p.add_argument("url")
p.add_argument("duration", type=float)
p.add_argument("--key")
p.add_argument("--require-signing", action="store_true")
p.add_argument("--silent-at", type=float, default=None, help="stop all output (heartbeat loss)")
p.add_argument("--silent-for", type=float, default=None, help="how long the silence lasts (default: to the end)")
p.add_argument("--posctl-at", type=float, default=None, help="pilot switches to POSCTL")
p.add_argument("--battery", type=int, default=90)
p.add_argument("--position-hz", type=float, default=None, help="position rate until asked (default: 20 Hz, no intervals)")
p.add_argument("--interval-from", type=float, default=0.0, help="ignore SET_MESSAGE_INTERVAL before this time")
p.add_argument("--reboot-after-silence", action="store_true", help="streams back at their defaults after the silence")
p.add_argument("--geoid", type=float, default=25.0, help="the geoid's height above the ellipsoid, m")
a = p.parse_args()

if a.url.startswith("serial:"):
    path, baud = a.url[len("serial:"):].rsplit(":", 1)
    m = mavutil.mavlink_connection(path, baud=int(baud), source_system=1, source_component=1, dialect="common")
else:
    m = mavutil.mavlink_connection(a.url, source_system=1, source_component=1, dialect="common")
m.mav.srcSystem, m.mav.srcComponent = 1, 1
unsigned_rejected = [0]
if a.key:
    def allow_unsigned(mav_, msgId):
        if a.require_signing:
            unsigned_rejected[0] += 1
            return False
        return True
    m.setup_signing(bytes.fromhex(a.key), sign_outgoing=True, allow_unsigned_callback=allow_unsigned)

OFFBOARD = 6 << 16
POSCTL = 3 << 16
LOITER = (4 << 16) | (3 << 24)
RTL = (4 << 16) | (5 << 24)
LAND = (4 << 16) | (6 << 24)
INT32, REAL32 = mav.MAV_PARAM_TYPE_INT32, mav.MAV_PARAM_TYPE_REAL32
# name: [value, type], PX4 main's defaults.
params = {"COM_OF_LOSS_T": [1.0, REAL32], "COM_OBL_RC_ACT": [0, INT32],
          "NAV_RCL_ACT": [2, INT32], "NAV_DLL_ACT": [0, INT32]}
names = list(params)
params_set = []
fallback = None  # the failsafe's mode while the offboard signal is lost


def wire_value(value, kind):
    return struct.unpack("<f", struct.pack("<i", value))[0] if kind == INT32 else value


def send_param(name):
    value, kind = params[name]
    m.mav.param_value_send(name.encode(), wire_value(value, kind), kind, len(names), names.index(name))


def loss_mode():
    return {1: LOITER, 3: LAND, 7: LOITER}.get(params["NAV_RCL_ACT"][0], RTL)
mode = POSCTL
armed = False
pos = [0.0, 0.0, -2.0]
vel = [0.0, 0.0, 0.0]
target = None
setpoint_times = []
offboard_times = []
last_sp = None
denied = 0
offboard_accepted = 0
accepted_at = None
heartbeats_from_gcs = 0
t0 = time.time()
boot_t0 = t0  # time_boot_ms and TIMESYNC count from here
last_hb = 0.0
last_pos = 0.0
last_gps = 0.0
LAT0, LON0 = -33.724223, 150.679736  # the EKF origin, on the water
origin_requests = 0
last_step = t0
default_period = 1.0 / a.position_hz if a.position_hz else 0.05
position_period = default_period
interval_requests = []
was_silent = False
timesyncs_answered = 0

while time.time() - t0 < a.duration:
    now = time.time()
    t = now - t0
    silent = a.silent_at is not None and t >= a.silent_at and (
        a.silent_for is None or t < a.silent_at + a.silent_for)
    if was_silent and not silent and a.reboot_after_silence:
        position_period = default_period
        boot_t0, armed, mode, fallback = now, False, POSCTL, None
    was_silent = silent
    signal = bool(setpoint_times) and now - setpoint_times[-1] <= params["COM_OF_LOSS_T"][0]
    if mode == OFFBOARD and fallback is None and not signal:
        fallback = loss_mode()
    elif fallback is not None and signal:
        fallback = None
    if a.posctl_at is not None and t >= a.posctl_at and mode == OFFBOARD:
        mode, fallback = POSCTL, None
    msg = m.recv_match(blocking=True, timeout=0.005)
    if msg is not None and not silent:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            heartbeats_from_gcs += 1
        elif kind == "TIMESYNC" and msg.tc1 == 0:
            timesyncs_answered += 1
            m.mav.timesync_send(int((now - boot_t0) * 1e9), msg.ts1)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            setpoint_times.append(now)
            if mode == OFFBOARD and fallback is None:
                offboard_times.append(now)
            last_sp = {"x": msg.x, "y": msg.y, "z": msg.z, "vx": msg.vx, "vy": msg.vy, "vz": msg.vz,
                       "afx": msg.afx, "afy": msg.afy, "afz": msg.afz, "yaw": msg.yaw,
                       "type_mask": msg.type_mask, "frame": msg.coordinate_frame,
                       "target_system": msg.target_system}
            target = (msg.x, msg.y, msg.z)
        elif kind == "PARAM_REQUEST_READ":
            name = msg.param_id if msg.param_index < 0 else (
                names[msg.param_index] if msg.param_index < len(names) else None)
            if name in params:
                send_param(name)
        elif kind == "PARAM_SET" and msg.param_id in params:
            kind_held = params[msg.param_id][1]
            if msg.param_type == kind_held:
                v = msg.param_value
                if kind_held == INT32:
                    v = struct.unpack("<i", struct.pack("<f", v))[0]
                params[msg.param_id][0] = v
                params_set.append([msg.param_id, v])
                send_param(msg.param_id)
        elif kind == "COMMAND_LONG":
            result = mav.MAV_RESULT_UNSUPPORTED
            if msg.command == mav.MAV_CMD_DO_SET_MODE:
                custom = (int(msg.param2) << 16) | (int(msg.param3) << 24)
                fallback = None
                if int(msg.param2) == 6:
                    if signal:
                        mode, result = OFFBOARD, mav.MAV_RESULT_ACCEPTED
                        accepted_at = accepted_at or t
                        offboard_accepted += 1
                    else:
                        result = mav.MAV_RESULT_DENIED
                        denied += 1
                else:
                    mode, result = custom, mav.MAV_RESULT_ACCEPTED
            elif msg.command == mav.MAV_CMD_COMPONENT_ARM_DISARM:
                armed, result = msg.param1 > 0.5, mav.MAV_RESULT_ACCEPTED
            elif msg.command == mav.MAV_CMD_SET_MESSAGE_INTERVAL and a.position_hz:
                if t < a.interval_from:
                    continue
                interval_requests.append({"t": t, "id": int(msg.param1), "us": msg.param2})
                if int(msg.param1) == mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED and msg.param2 > 0:
                    position_period = msg.param2 / 1e6
                result = mav.MAV_RESULT_ACCEPTED
            elif msg.command == mav.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) == 49:
                origin_requests += 1
                m.mav.gps_global_origin_send(int(LAT0 * 1e7), int(LON0 * 1e7), int(round(-a.geoid * 1000)), 1_000_000)
                result = mav.MAV_RESULT_ACCEPTED
            elif msg.command == mav.MAV_CMD_NAV_LAND:
                mode, fallback, result = LAND, None, mav.MAV_RESULT_ACCEPTED
            m.mav.command_ack_send(msg.command, result)
    # Point mass: first-order towards the target in OFFBOARD.
    dt = now - last_step
    last_step = now
    flown = fallback if fallback is not None else mode
    if flown == OFFBOARD and target is not None:
        for i in range(3):
            v = (target[i] - pos[i]) * 1.5
            vel[i] = v
            pos[i] += v * dt
    if not silent and now - last_hb >= 0.5:
        last_hb = now
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mav.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        m.mav.heartbeat_send(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, base, flown, mav.MAV_STATE_ACTIVE)
        m.mav.sys_status_send(0, 0, 0, 500, 12000, 100, a.battery, 0, 0, 0, 0, 0, 0)
        m.mav.extended_sys_state_send(0, mav.MAV_LANDED_STATE_IN_AIR)
    if not silent and now - last_pos >= position_period:
        last_pos = now
        boot_ms = int((now - boot_t0) * 1000)
        m.mav.local_position_ned_send(boot_ms, pos[0], pos[1], pos[2], vel[0], vel[1], vel[2])
        m.mav.attitude_send(boot_ms, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0)
    if not silent and now - last_gps >= 1.0:
        last_gps = now
        amsl_mm = int(round((-a.geoid - pos[2]) * 1000))
        m.mav.gps_raw_int_send(int((now - boot_t0) * 1e6), mav.GPS_FIX_TYPE_RTK_FIXED, int(LAT0 * 1e7), int(LON0 * 1e7),
                               amsl_mm, 70, 120, 0, 0, 20, alt_ellipsoid=amsl_mm + int(round(a.geoid * 1000)))

win = offboard_times[len(offboard_times) // 4:]
rate = (len(win) - 1) / (win[-1] - win[0]) if len(win) > 2 else 0.0
sig = m.mav.signing if a.key else None
print(json.dumps({
    "setpoints": len(setpoint_times),
    "offboard_setpoints": len(offboard_times),
    "offboard_rate_hz": rate,
    "offboard_accepted_at_s": accepted_at,
    "offboard_denied": denied,
    "offboard_accepted": offboard_accepted,
    "armed": armed,
    "mode": fallback if fallback is not None else mode,
    "params_set": params_set,
    "last_setpoint": last_sp,
    "heartbeats_from_gcs": heartbeats_from_gcs,
    "interval_requests": interval_requests,
    "origin_requests": origin_requests,
    "timesyncs_answered": timesyncs_answered,
    "unsigned_rejected": unsigned_rejected[0],
    "bad_signature": getattr(sig, "badsig_count", None) if sig else None,
    "good_signed": getattr(sig, "goodsig_count", None) if sig else None,
}))
