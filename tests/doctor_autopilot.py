#!/usr/bin/env python3
"""An ArduCopter in GUIDED that reports its GPS fix and its UTC, played by pymavlink, for
`foxhunt doctor`'s tests (tests/doctor_cli.rs): the built-in sim-vehicle sends neither.

It listens (udpin), and once the first frame has told it where foxhunt is, sends heartbeats at 1 Hz,
GLOBAL_POSITION_INT at 10 Hz, and GPS_RAW_INT and SYSTEM_TIME at 1 Hz: the fix type and satellites
given, and this machine's UTC shifted by --clock-offset-s (the autopilot's clock ahead by that much).
It prints {"ev": "ready", "port": N} first, then nothing; it ignores what it receives.
"""

import argparse
import json
import os
import sys
import time

p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
p.add_argument("--connect", default="udpin:127.0.0.1:0")
p.add_argument("--fix-type", type=int, default=3, help="GPS_FIX_TYPE: 1 no fix, 3 3D")
p.add_argument("--satellites", type=int, default=12)
p.add_argument("--clock-offset-s", type=float, default=0.0, help="the autopilot's UTC minus this machine's")
p.add_argument("--duration", type=float, default=60.0)
args = p.parse_args()
os.environ["MAVLINK20"] = "1"
from pymavlink import mavutil  # noqa: E402

mavlink = mavutil.mavlink
GUIDED = 4
conn = mavutil.mavlink_connection(args.connect, source_system=1, source_component=1, dialect="ardupilotmega")
print(json.dumps({"ev": "ready", "port": conn.port.getsockname()[1]}), flush=True)

start = time.monotonic()
next_hb = next_fix = next_status = 0.0
heard = False
while time.monotonic() - start < args.duration:
    # udpin replies to whoever spoke last: wait to be spoken to.
    while conn.recv_match(blocking=False) is not None:
        heard = True
    t = time.monotonic() - start
    if heard:
        boot_ms = int(t * 1000)
        if t >= next_hb:
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            conn.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, base, GUIDED,
                                    mavlink.MAV_STATE_ACTIVE)
            next_hb = t + 1.0
        if t >= next_fix:
            conn.mav.global_position_int_send(boot_ms, 374_275_000, -1_221_697_000, 40_000, 10_000, 0, 0, 0, 0)
            next_fix = t + 0.1
        if t >= next_status:
            conn.mav.gps_raw_int_send(int(time.time() * 1e6), args.fix_type, 374_275_000, -1_221_697_000, 40_000,
                                      80, 120, 0, 0, args.satellites)
            conn.mav.system_time_send(int((time.time() + args.clock_offset_s) * 1e6), boot_ms)
            next_status = t + 1.0
    time.sleep(0.01)
sys.exit(0)
