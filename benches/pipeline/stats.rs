//! Percentiles and medians of the measured latencies.

/// p50, p99 and max of `v` (sorted here), in µs from ns.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Pct {
    pub(crate) p50: f64,
    pub(crate) p99: f64,
    pub(crate) max: f64,
    pub(crate) n: usize,
}

pub(crate) fn pct(v: &mut [i64]) -> Pct {
    v.sort_unstable();
    if v.is_empty() {
        return Pct {
            p50: f64::NAN,
            p99: f64::NAN,
            max: f64::NAN,
            n: 0,
        };
    }
    let at = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1] as f64 / 1e3;
    Pct {
        p50: at(0.5),
        p99: at(0.99),
        max: v[v.len() - 1] as f64 / 1e3,
        n: v.len(),
    }
}

pub(crate) fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => 0.5 * (v[n / 2 - 1] + v[n / 2]),
    }
}
