#!/usr/bin/env python3
"""Read a cablearm recording with the standard MCAP tools for Python.

    pip install mcap mcap-ros2-support
    python3 examples/python/read_run.py runs/<run id>.mcap

Prints, as one JSON object, the joint-angle extremes of /arm/joint_target (degrees, with the
joint's name and the mission time in seconds) and the largest tracking error of the tip that the
decoupler reconstructed from the measured cables (/arm/joint_estimate, millimetres).
"""

import json
import math
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def extremes(path):
    low = high = None  # (degrees, joint name, mission time s)
    worst = None  # (tip error mm, mission time s)
    counts = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, msg in reader.iter_decoded_messages(
            topics=["/arm/joint_target", "/arm/joint_estimate"]
        ):
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            # publish_time is the sample's stamp: mission time in nanoseconds.
            t = message.publish_time * 1e-9
            if channel.topic == "/arm/joint_target":
                for i, q in enumerate(msg.q):
                    deg = math.degrees(q)
                    if low is None or deg < low[0]:
                        low = (deg, f"Theta{i + 1}", t)
                    if high is None or deg > high[0]:
                        high = (deg, f"Theta{i + 1}", t)
            else:
                err = msg.tip_error * 1e3
                if worst is None or err > worst[0]:
                    worst = (err, t)
    if low is None:
        raise SystemExit(f"{path}: no /arm/joint_target messages")

    def named(e):
        return {"value": e[0], "joint": e[1], "t_s": e[2]}

    return {
        "messages": counts,
        "joint_range_deg": {"min": named(low), "max": named(high)},
        "tip_error_max_mm": None if worst is None else {"value": worst[0], "t_s": worst[1]},
    }


if __name__ == "__main__":
    if len(sys.argv) != 2:
        raise SystemExit("usage: read_run.py FILE.mcap")
    print(json.dumps(extremes(sys.argv[1])))
