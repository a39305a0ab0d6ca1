//! Control rates, ticks and their stamps, and how long a mission segment may last.

/// The control rates a run may have, Hz: from a step a second to the 10 kHz past which no
/// drive bus streams positions.
pub const RATE_RANGE_HZ: (f64, f64) = (1.0, 10_000.0);

/// The most ticks a mission may have at its rate: a plan is held whole (about 360 B a tick, so
/// 360 MB at this limit), and it is 1000 s at 1 kHz.
pub const MAX_TICKS: u64 = 1_000_000;

/// The longest a mission segment may last, s.
pub const MAX_SEGMENT_S: f64 = 3600.0;

/// A command-line span of time (`--duration SECONDS`): a finite number of seconds above 0 and
/// below 10⁹, or the one-line reason it is not (clap names the flag).
pub fn parse_duration_s(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 && v < 1e9 => Ok(v),
        Ok(_) => Err("must be a number of seconds above 0".into()),
        Err(e) => Err(e.to_string()),
    }
}

/// A time offset on the command line, in seconds: a finite number, 0 or more (below 1e9).
pub fn parse_offset_s(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && (0.0..1e9).contains(&v) => Ok(v),
        Ok(_) => Err("must be a number of seconds, 0 or more".into()),
        Err(e) => Err(e.to_string()),
    }
}

/// Checks a control rate given as `flag`: a finite number of Hz within [`RATE_RANGE_HZ`] whose
/// period is a whole number of nanoseconds, so every tick's stamp is exact. The error is one
/// line naming `flag`.
pub fn check_rate(flag: &str, rate_hz: f64) -> Result<(), String> {
    let (lo, hi) = RATE_RANGE_HZ;
    if !(rate_hz.is_finite() && (lo..=hi).contains(&rate_hz)) {
        return Err(format!(
            "{flag} {rate_hz}: the control rate must be a number of Hz from {lo} to {hi}"
        ));
    }
    let period_ns = 1e9 / rate_hz;
    if (period_ns - period_ns.round()).abs() > 1e-6 {
        return Err(format!(
            "{flag} {rate_hz}: its period, {period_ns:.3} ns, is not a whole number of \
             nanoseconds (the stamps are); take a rate that divides a second evenly, e.g. 1000, \
             500 or 250"
        ));
    }
    Ok(())
}

/// The mission time of control tick `k` at `rate_hz`, ns (the stamp every stream carries).
pub fn tick_stamp_ns(k: u64, rate_hz: f64) -> u64 {
    (k as f64 * 1e9 / rate_hz).round() as u64
}

/// The control tick nearest to mission time `stamp_ns` at `rate_hz`.
pub fn stamp_tick(stamp_ns: u64, rate_hz: f64) -> u64 {
    (stamp_ns as f64 * rate_hz / 1e9).round() as u64
}
