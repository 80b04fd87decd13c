#!/usr/bin/env python3
"""A ground station, written with pymavlink's mavutil (what MAVProxy is built on), flying foxhunt's
simulated copter: connect, wait for its heartbeat, switch modes both ways ArduCopter takes them
(SET_MODE and COMMAND_LONG DO_SET_MODE), send velocity setpoints in GUIDED, then LOITER, and report
everything it saw as one JSON object on stdout.

Usage: copter_client.py ADDRESS [--vn M_S] [--ve M_S] [--seconds S]
The MAVLink version is pymavlink's choice at import: MAVLINK20=1 in the environment selects 2,
otherwise it speaks 1 (and switches to 2 only if the first frame it hears is a MAVLink 2 frame).
"""

import argparse
import json
import sys
import time

from pymavlink import mavutil

# Velocity only: ignore position (1|2|4), acceleration (64|128|256), yaw (1024) and yaw rate (2048).
VELOCITY_ONLY = 0b0000_1101_1100_0111
GUIDED, LOITER = 4, 5


class Client:
    def __init__(self, address, timeout_s):
        self.m = mavutil.mavlink_connection(address, source_system=255, source_component=190)
        self.t0 = time.monotonic()
        self.deadline = self.t0 + timeout_s
        self.positions = []  # [t_s, lat_e7, lon_e7, relative_alt_mm, vx_cm_s, vy_cm_s, phase]
        self.local = []  # [t_s, x_m, y_m, z_m, phase]
        self.heartbeats = []  # [t_s, custom_mode, base_mode]
        self.acks = []  # [command, result]
        self.magics = set()  # first byte of each frame heard: 254 MAVLink 1, 253 MAVLink 2
        self.phase = "connect"
        self.last_gcs_heartbeat = 0.0

    def now(self):
        return time.monotonic() - self.t0

    def gcs_heartbeat(self):
        # A ground station announces itself; for a udpin copter this is also how it learns where to reply.
        if self.now() - self.last_gcs_heartbeat >= 0.5:
            self.m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self.last_gcs_heartbeat = self.now()

    def pump(self, until_s):
        """Reads and records messages until `until_s` (client time), heartbeating as a GCS does."""
        while self.now() < until_s:
            if time.monotonic() > self.deadline:
                raise TimeoutError(f"overall timeout in phase {self.phase}")
            self.gcs_heartbeat()
            msg = self.m.recv_match(blocking=True, timeout=0.05)
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            self.record(msg)

    def record(self, msg):
        if msg.get_srcSystem() != 1:
            return
        self.magics.add(msg.get_msgbuf()[0])
        t = round(self.now(), 3)
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self.heartbeats.append([t, msg.custom_mode, msg.base_mode])
        elif kind == "GLOBAL_POSITION_INT":
            self.positions.append([t, msg.lat, msg.lon, msg.relative_alt, msg.vx, msg.vy, self.phase])
        elif kind == "LOCAL_POSITION_NED":
            self.local.append([t, msg.x, msg.y, msg.z, self.phase])
        elif kind == "COMMAND_ACK":
            self.acks.append([msg.command, msg.result])

    def wait_for(self, predicate, what):
        while not predicate():
            if time.monotonic() > self.deadline:
                raise TimeoutError(f"waiting for {what}")
            self.pump(self.now() + 0.05)

    def mode_is(self, mode):
        return lambda: bool(self.heartbeats) and self.heartbeats[-1][1] == mode


def main():
    p = argparse.ArgumentParser()
    p.add_argument("address")
    p.add_argument("--vn", type=float, default=2.0, help="north velocity, m/s")
    p.add_argument("--ve", type=float, default=1.0, help="east velocity, m/s")
    p.add_argument("--seconds", type=float, default=3.0, help="how long to send the velocity")
    p.add_argument("--timeout", type=float, default=20.0)
    args = p.parse_args()
    c = Client(args.address, args.timeout)

    c.wait_for(lambda: c.heartbeats, "the first heartbeat")
    c.m.target_system, c.m.target_component = 1, 1
    c.wait_for(lambda: c.positions, "a position")

    # LOITER by the SET_MODE message, back to GUIDED by COMMAND_LONG (mavutil's set_mode for ArduPilot).
    c.phase = "loiter_first"
    c.m.mav.set_mode_send(1, mavutil.mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, LOITER)
    c.wait_for(c.mode_is(LOITER), "LOITER")
    c.phase = "to_guided"
    c.m.set_mode("GUIDED")
    c.wait_for(c.mode_is(GUIDED), "GUIDED")
    c.pump(c.now() + 0.3)

    c.phase = "guided"
    start = c.now()
    sent = 0
    while c.now() < start + args.seconds:
        c.m.mav.set_position_target_local_ned_send(
            0, 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY,
            0, 0, 0, args.vn, args.ve, 0, 0, 0, 0, 0, 0)
        sent += 1
        c.pump(c.now() + 0.1)
    guided_s = c.now() - start

    # LOITER again, setpoints still coming: the copter must ignore them and stop.
    c.phase = "loiter"
    c.m.set_mode("LOITER")
    loiter_start = c.now()
    while c.now() < loiter_start + 2.5:
        c.m.mav.set_position_target_local_ned_send(
            0, 1, 1, mavutil.mavlink.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY,
            0, 0, 0, args.vn, args.ve, 0, 0, 0, 0, 0, 0)
        c.pump(c.now() + 0.1)

    json.dump({
        "wire_protocol": c.m.WIRE_PROTOCOL_VERSION,
        "magics": sorted(c.magics),
        "setpoints_sent": sent,
        "guided_s": guided_s,
        "heartbeats": c.heartbeats,
        "acks": c.acks,
        "positions": c.positions,
        "local": c.local,
    }, sys.stdout)
    print()


if __name__ == "__main__":
    main()
