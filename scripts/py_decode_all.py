#!/usr/bin/env python3
"""Decode every message of an MCAP recording with the standard Python readers (mcap and
mcap-ros2-support): the baseline that `cargo bench --bench analyze` times beside
`cablearm analyze`. Prints one JSON object: messages decoded and seconds taken."""

import json
import sys
import time

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

start = time.perf_counter()
n = 0
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    for _schema, _channel, _message, _decoded in reader.iter_decoded_messages():
        n += 1
print(json.dumps({"messages": n, "seconds": time.perf_counter() - start}))
