#!/bin/sh
# Makes the seed corpus of both fuzz targets: fuzz/corpus/analyze and fuzz/corpus/recover.
#
# The synthetic recordings of examples/make_seeds.rs, and one real lockstep recording of a
# 10 ms mission (all five streams, the recorder's metadata, its faults), each with cut and
# flipped variants. The real one needs the cablearm binary: $CABLEARM if set, else it is built
# with `cargo run --release`; NO_RECORDING=1 leaves it out.
set -eu
cd "$(dirname "$0")"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT INT TERM
recording=
if [ "${NO_RECORDING:-0}" != 1 ]; then
    cat >"$tmp/mission.toml" <<'TOML'
[[mission.segments]]
kind = "line"
to_mm = [1999.9, 0, 0.1]
duration_s = 0.01
TOML
    if [ -n "${CABLEARM:-}" ]; then
        "$CABLEARM" launch --lockstep --scenario "$tmp/mission.toml" --record "$tmp/lockstep.mcap" >/dev/null 2>&1
    else
        (cd .. && cargo run --release --quiet -- launch --lockstep \
            --scenario "$tmp/mission.toml" --record "$tmp/lockstep.mcap" >/dev/null 2>&1)
    fi
    recording="$tmp/lockstep.mcap"
fi
# shellcheck disable=SC2086 # no recording is no argument
cargo run --release --quiet --example make_seeds -- corpus/analyze $recording
mkdir -p corpus/recover
cp corpus/analyze/* corpus/recover/
