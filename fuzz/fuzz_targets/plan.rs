//! Arbitrary text through what `cablearm plan --scenario FILE` does: the scenario's TOML parsed
//! and validated, then, if it is valid, the mission built, planned and checked. Any input must
//! give a plan or a one-line error, never a panic, an abort or an allocation past the plan's
//! stated limit (debug assertions on, so an overflow is a crash too).
//!
//! The plan runs at 10 Hz (a period of whole nanoseconds), so a default-length mission is 801
//! ticks and each input costs milliseconds; the first byte picks another rate from a short
//! list, the extremes of the accepted range and a few refused ones among them.

#![no_main]

use libfuzzer_sys::fuzz_target;

/// Rates the first byte picks from (Hz): accepted ones and refused ones.
const RATES: [f64; 8] = [10.0, 1.0, 4.0, 20.0, 3.0, 0.0, f64::NAN, 1e9];

fuzz_target!(|data: &[u8]| {
    let Some((&pick, rest)) = data.split_first() else {
        return;
    };
    let Ok(text) = std::str::from_utf8(rest) else {
        return;
    };
    let rate = RATES[pick as usize % RATES.len()];
    let sc = match scenario::Scenario::from_toml_str(text) {
        Ok(sc) => sc,
        Err(e) => {
            one_line(&e.to_string());
            return;
        }
    };
    match planner::plan::plan(&sc, rate) {
        Ok(plan) => {
            assert!(!plan.ticks.is_empty(), "a plan without ticks");
            assert!(plan.ticks.len() as u64 <= scenario::MAX_TICKS);
            for t in &plan.ticks {
                assert!(
                    t.q.iter().chain(t.qd.iter()).all(|v| v.is_finite()),
                    "a plan with a number that is not finite"
                );
            }
        }
        Err(e) => one_line(&e.to_string()),
    }
});

/// The CLI prints an error as one line.
fn one_line(text: &str) {
    assert!(!text.contains('\n'), "an error of more than one line: {text:?}");
}
