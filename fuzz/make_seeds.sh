#!/bin/sh
# Makes the seed corpus of the fuzz targets: fuzz/corpus/analyze and fuzz/corpus/recover, and
# fuzz/corpus/plan (scenario files, each after one byte that picks the rate).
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

# Scenarios: each table the scenario has, custom segments of each kind, injected faults.
mkdir -p corpus/plan
seed() { printf '\000%s\n' "$2" >"corpus/plan/$1.toml"; }
seed empty ''
seed short '[[mission.segments]]
kind = "arc"
via_mm = [1999.726, 14.808, 14.808]
to_mm = [1998.904, 29.606, 29.606]
duration_s = 2'
seed line '[[mission.segments]]
kind = "line"
to_mm = [1990, 0, 100]
duration_s = 3'
seed circle '[[mission.segments]]
kind = "circle"
centre_mm = [1990, 0, 20]
normal = [1, 0, 0]
duration_s = 4'
seed mission '[mission]
circle_radius_mm = 20.0
circle_s = 10.0
insert_s = 12.0
[limits]
min_clearance_mm = 4.0
max_tracking_error_mm = 0.5'
seed robot '[robot]
pitch_mm = 210.0
joint_limit_deg = 40.0
[tank]
radius_mm = 170.0
near_opening_radius_mm = 85.0'
seed drives '[drives]
tau_ms = 12.0
max_speed_mm_s = 25.0
max_accel_mm_s2 = 120.0
[control]
integral_gain_per_s = 100.0
lead_ms = 20.0'
seed plant '[plant]
tau_ms = 15.0
gain_error_pct = 2.0
noise_um = 1.0
seed = 11
[[plant.faults]]
kind = "stick"
cable = 14
at_s = 25.0
[[plant.faults]]
kind = "slip"
cable = 3
at_s = 27.0
slip_mm = 0.5'
