#!/usr/bin/env python3
"""An ArduCopter in GUIDED (or a PX4 in OFFBOARD), played by pymavlink, for foxhunt's link tests.

It is an independent MAVLink implementation on the other end of a real socket: it streams heartbeats
at 1 Hz (and one at once on every mode change), GLOBAL_POSITION_INT and ATTITUDE at 10 Hz, flies
simple kinematics from the velocity setpoints it receives (stopping 3 s after the last one, as
GUIDED does), answers mode, arm, takeoff, RTL, LAND and stream requests, and follows a schedule of
trouble given on the command line. Everything it receives, and every scheduled event, is logged as
one JSON object per line with its time on this process's monotonic clock (seconds since start), so
that a test can measure rates and latencies on one clock.

As PX4 does, the PX4 fake refuses a switch into OFFBOARD (the pilot's, scheduled, or by command)
unless a setpoint arrived within the last 0.5 s; it may start in OFFBOARD (--start-mode), as if
handed over before the test began.

Schedule: comma-separated T:ACTION items, T in seconds since start:
  T:mode=NAME      the pilot switches mode (GUIDED LOITER RTL LAND STABILIZE; PX4: OFFBOARD POSCTL
                   AUTO.LOITER ...); a refused switch is logged as mode_refused
  T:cut=S          send nothing for S seconds (all telemetry and heartbeats)
  T:garbage        random bytes, some of them MAVLink start markers
  T:truncated      the first half of a GLOBAL_POSITION_INT frame
  T:duplicate      one GLOBAL_POSITION_INT frame sent twice
  T:reorder        two GLOBAL_POSITION_INT frames, the newer one first
  T:jump           one GLOBAL_POSITION_INT 300 m away (a GPS glitch), then the true position again
  T:intruder=S     for S seconds a second vehicle (system id + 1) streams on the same link
  T:stop           exit
"""

import argparse
import json
import math
import os
import random
import select
import sys
import time

ARDUCOPTER = {"STABILIZE": 0, "AUTO": 3, "GUIDED": 4, "LOITER": 5, "RTL": 6, "LAND": 9, "BRAKE": 17}
PX4 = {
    "MANUAL": (1, 0), "ALTCTL": (2, 0), "POSCTL": (3, 0), "OFFBOARD": (6, 0),
    "AUTO.LOITER": (4, 3), "AUTO.RTL": (4, 5), "AUTO.LAND": (4, 6), "AUTO.TAKEOFF": (4, 2),
}


def parse_args():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--connect", required=True, help="pymavlink address: udpout:H:P, udpin:H:0, tcpin:H:0, tcp:H:P")
    p.add_argument("--mavlink", type=int, choices=(1, 2), default=2)
    p.add_argument("--autopilot", choices=("ardupilot", "px4"), default="ardupilot")
    p.add_argument("--sysid", type=int, default=1)
    p.add_argument("--home", default="37.4275,-122.1697")
    p.add_argument("--start-mode", default=None, help="default GUIDED (ArduPilot) / OFFBOARD (PX4)")
    p.add_argument("--duration", type=float, default=10.0)
    p.add_argument("--schedule", default="")
    p.add_argument("--no-interval-ack", action="store_true", help="ignore SET_MESSAGE_INTERVAL (no ack)")
    p.add_argument("--stream-on-request", action="store_true", help="stream positions only once asked to")
    p.add_argument("--silent", action="store_true", help="never send anything (a vehicle that never answers)")
    p.add_argument("--log", default="-", help="JSON lines go here (default stdout)")
    return p.parse_args()


args = parse_args()
# pymavlink picks MAVLink 1 or 2 when it is imported.
if args.mavlink == 2:
    os.environ["MAVLINK20"] = "1"
else:
    os.environ.pop("MAVLINK20", None)
from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink
START = time.monotonic()
log_file = sys.stdout if args.log == "-" else open(args.log, "w", buffering=1)


def now():
    return time.monotonic() - START


def log(ev, **fields):
    fields = {"ev": ev, "t": round(now(), 4), **fields}
    log_file.write(json.dumps(fields) + "\n")
    log_file.flush()


def parse_schedule(text):
    items = []
    for item in filter(None, (s.strip() for s in text.split(","))):
        t, action = item.split(":", 1)
        name, _, arg = action.partition("=")
        items.append((float(t), name, arg))
    return sorted(items, key=lambda x: x[0])


class Vehicle:
    def __init__(self, px4):
        self.px4 = px4
        lat, lon = (float(v) for v in args.home.split(","))
        self.home = (lat, lon)
        self.north = 0.0
        self.east = 0.0
        self.alt = 10.0
        self.alt_target = 10.0
        self.yaw = 0.0
        self.vel = (0.0, 0.0)
        self.yaw_rate = 0.0
        self.last_setpoint = -1e9
        # Any setpoint for us, in any mode: what PX4 checks before it enters OFFBOARD.
        self.last_offboard_signal = -1e9
        self.armed = True
        self.set_mode(args.start_mode or ("OFFBOARD" if px4 else "GUIDED"))

    def set_mode(self, name):
        if self.px4:
            main, sub = PX4[name]
            self.custom_mode = (main << 16) | (sub << 24)
        else:
            self.custom_mode = ARDUCOPTER[name]
        self.mode = name

    def offboard_refused(self, name):
        """PX4 enters OFFBOARD only while setpoints arrive (the last within 0.5 s)."""
        return self.px4 and name == "OFFBOARD" and now() - self.last_offboard_signal > 0.5

    def set_custom_mode(self, params):
        """True if switched, False for an unknown mode, None when PX4 refuses OFFBOARD."""
        if self.px4:
            main, sub = int(params[1]), int(params[2])
            for name, (m, s) in PX4.items():
                if (m, s) == (main, sub) or (m == main and main != 4):
                    if self.offboard_refused(name):
                        return None
                    self.set_mode(name)
                    return True
            return False
        for name, number in ARDUCOPTER.items():
            if number == int(params[1]):
                self.set_mode(name)
                return True
        return False

    def commanded(self):
        return self.mode == ("OFFBOARD" if self.px4 else "GUIDED")

    def step(self, dt):
        if self.commanded() and now() - self.last_setpoint < 3.0:
            vn, ve = self.vel
            self.yaw = (self.yaw + self.yaw_rate * dt) % (2 * math.pi)
        else:
            vn, ve = 0.0, 0.0
        self.north += vn * dt
        self.east += ve * dt
        climb = max(-2.0 * dt, min(2.0 * dt, self.alt_target - self.alt))
        self.alt += climb

    def lat_lon_e7(self, north=None, east=None):
        north = self.north if north is None else north
        east = self.east if east is None else east
        lat = self.home[0] + math.degrees(north / 6378137.0)
        lon = self.home[1] + math.degrees(east / (6378137.0 * math.cos(math.radians(self.home[0]))))
        return int(round(lat * 1e7)), int(round(lon * 1e7))


def heartbeat(mav, v):
    base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED  # ArduCopter keeps GUIDED_ENABLED in LOITER
    if v.armed:
        base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    autopilot = mavlink.MAV_AUTOPILOT_PX4 if v.px4 else mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
    return mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, autopilot, base, v.custom_mode, mavlink.MAV_STATE_ACTIVE)


def position(mav, v, boot_ms, north=None, east=None):
    lat, lon = v.lat_lon_e7(north, east)
    hdg = int(math.degrees(v.yaw) * 100) % 36000
    vn, ve = v.vel if v.commanded() else (0.0, 0.0)
    return mav.global_position_int_encode(
        boot_ms, lat, lon, int((v.alt + 30.0) * 1000), int(v.alt * 1000), int(vn * 100), int(ve * 100), 0, hdg)


def attitude(mav, v, boot_ms):
    yaw = v.yaw if v.yaw <= math.pi else v.yaw - 2 * math.pi
    return mav.attitude_encode(boot_ms, 0.0, 0.0, yaw, 0.0, 0.0, v.yaw_rate)


def main():
    conn = mavutil.mavlink_connection(args.connect, source_system=args.sysid, source_component=1, dialect="ardupilotmega")
    # Stay in the version asked for: pymavlink would switch to MAVLink 2 on a first byte of 0xFD.
    conn.first_byte = False
    if args.connect.startswith("udpin"):
        log("ready", port=conn.port.getsockname()[1])
    elif args.connect.startswith("tcpin"):
        log("ready", port=conn.listen.getsockname()[1])
    else:
        log("ready")
    v = Vehicle(args.autopilot == "px4")
    intruder_mav = mavlink.MAVLink(conn, srcSystem=args.sysid + 1, srcComponent=1)
    intruder = Vehicle(v.px4)
    intruder.north, intruder.east = 500.0, -500.0
    schedule = parse_schedule(args.schedule)
    streaming = not args.stream_on_request
    cut_until = -1.0
    intruder_until = -1.0
    next_hb = 0.0
    next_fix = 0.0
    last_fix_t = None
    boot_offset_ms = 100_000
    last_step = now()

    def boot_ms():
        return boot_offset_ms + int(now() * 1000)

    def send(msg, mav=None):
        if args.silent or now() < cut_until:
            return
        (mav or conn.mav).send(msg)

    def ack(command, result):
        send(conn.mav.command_ack_encode(command, result))

    def handle(m):
        nonlocal streaming
        kind = m.get_type()
        stx = m.get_msgbuf()[0]
        src = (m.get_srcSystem(), m.get_srcComponent())
        if kind == "BAD_DATA":
            log("bad_data", stx=stx)
        elif kind == "HEARTBEAT":
            log("heartbeat", src_system=src[0], src_component=src[1], type=m.type, autopilot=m.autopilot, stx=stx)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            log("setpoint", src_system=src[0], src_component=src[1], target_system=m.target_system,
                target_component=m.target_component, frame=m.coordinate_frame, type_mask=m.type_mask,
                vx=m.vx, vy=m.vy, vz=m.vz, yaw_rate=m.yaw_rate, stx=stx, mode=v.mode)
            if m.target_system == args.sysid:
                v.last_offboard_signal = now()
            if m.target_system == args.sysid and v.commanded():
                v.vel = (m.vx, m.vy)
                v.yaw_rate = m.yaw_rate
                v.last_setpoint = now()
        elif kind == "COMMAND_LONG":
            params = [m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7]
            log("command", command=m.command, params=[p if p == p else None for p in params],
                target_system=m.target_system, stx=stx)
            if m.target_system != args.sysid:
                return
            if m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
                if not args.no_interval_ack:
                    streaming = True
                    ack(m.command, mavlink.MAV_RESULT_ACCEPTED)
            elif m.command == mavlink.MAV_CMD_DO_SET_MODE:
                switched = v.set_custom_mode(params)
                if switched:
                    ack(m.command, mavlink.MAV_RESULT_ACCEPTED)
                    send(heartbeat(conn.mav, v))
                    log("mode", mode=v.mode, custom_mode=v.custom_mode, by="command")
                elif switched is None:
                    ack(m.command, mavlink.MAV_RESULT_TEMPORARILY_REJECTED)
                    log("mode_refused", mode="OFFBOARD", by="command")
                else:
                    ack(m.command, mavlink.MAV_RESULT_DENIED)
            elif m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                v.armed = m.param1 == 1
                ack(m.command, mavlink.MAV_RESULT_ACCEPTED)
            elif m.command == mavlink.MAV_CMD_NAV_TAKEOFF:
                if v.armed:
                    v.alt_target = m.param7 - (30.0 if v.px4 else 0.0)
                    ack(m.command, mavlink.MAV_RESULT_ACCEPTED)
                else:
                    ack(m.command, mavlink.MAV_RESULT_DENIED)
            elif m.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                v.set_mode("AUTO.RTL" if v.px4 else "RTL")
                ack(m.command, mavlink.MAV_RESULT_ACCEPTED)
                send(heartbeat(conn.mav, v))
                log("mode", mode=v.mode, custom_mode=v.custom_mode, by="command")
            elif m.command == mavlink.MAV_CMD_NAV_LAND:
                v.set_mode("AUTO.LAND" if v.px4 else "LAND")
                ack(m.command, mavlink.MAV_RESULT_ACCEPTED)
                send(heartbeat(conn.mav, v))
                log("mode", mode=v.mode, custom_mode=v.custom_mode, by="command")
            else:
                ack(m.command, mavlink.MAV_RESULT_UNSUPPORTED)
        elif kind == "REQUEST_DATA_STREAM":
            log("request_data_stream", stream=m.req_stream_id, rate=m.req_message_rate, start_stop=m.start_stop,
                target_system=m.target_system, stx=stx)
            if m.target_system == args.sysid and m.start_stop:
                streaming = True
        else:
            log("message", type=kind, stx=stx)

    while now() < args.duration:
        t = now()
        while schedule and schedule[0][0] <= t:
            _, name, arg = schedule.pop(0)
            if name == "mode" and v.offboard_refused(arg):
                log("mode_refused", mode=arg, by="schedule", mode_now=v.mode)
            elif name == "mode":
                v.set_mode(arg)
                send(heartbeat(conn.mav, v))
                next_hb = now() + 1.0
                log("mode", mode=v.mode, custom_mode=v.custom_mode, by="schedule")
            elif name == "cut":
                cut_until = now() + float(arg)
                log("cut", seconds=float(arg), last_fix_t=last_fix_t)
            elif name == "garbage":
                junk = bytes(random.Random(7).randrange(256) for _ in range(200)) + b"\xfe\x09\x00\xfd\x20\x00"
                conn.write(junk)
                log("garbage", bytes=len(junk))
            elif name == "truncated":
                frame = position(conn.mav, v, boot_ms()).pack(conn.mav)
                conn.write(frame[: len(frame) // 2])
                log("truncated", bytes=len(frame) // 2)
            elif name == "duplicate":
                frame = position(conn.mav, v, boot_ms()).pack(conn.mav)
                conn.write(frame)
                conn.write(frame)
                log("duplicate", time_boot_ms=boot_ms())
            elif name == "reorder":
                ms = boot_ms()
                newer = position(conn.mav, v, ms + 50).pack(conn.mav)
                older = position(conn.mav, v, ms, north=v.north - 0.5).pack(conn.mav)
                conn.write(newer)
                conn.write(older)
                log("reorder", newer_ms=ms + 50, older_ms=ms)
            elif name == "jump":
                conn.mav.send(position(conn.mav, v, boot_ms(), north=v.north + 300.0))
                log("jump", metres=300.0)
            elif name == "intruder":
                intruder_until = now() + float(arg)
                log("intruder", system_id=args.sysid + 1, seconds=float(arg))
            elif name == "stop":
                log("done")
                return

        # Everything that arrived.
        while True:
            m = conn.recv_msg()
            if m is None:
                break
            handle(m)

        t = now()
        v.step(t - last_step)
        last_step = t
        if t >= next_hb:
            send(heartbeat(conn.mav, v))
            if t < intruder_until:
                send(heartbeat(intruder_mav, intruder), intruder_mav)
            next_hb += 1.0
        if t >= next_fix:
            if streaming:
                ms = boot_ms()
                if not args.silent and t >= cut_until:
                    last_fix_t = round(t, 4)
                send(position(conn.mav, v, ms))
                send(attitude(conn.mav, v, ms))
                if t < intruder_until:
                    send(position(intruder_mav, intruder, ms), intruder_mav)
            next_fix += 0.1
        if t >= cut_until > 0:
            log("cut_end")
            cut_until = -1.0
        wait = max(0.0, min(next_hb, next_fix, schedule[0][0] if schedule else 1e9) - now())
        try:
            select.select([conn.fd], [], [], min(wait, 0.01))
        except (OSError, ValueError):
            time.sleep(min(wait, 0.01))
    log("done")


if __name__ == "__main__":
    main()
