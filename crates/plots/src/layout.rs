//! Side-by-side panels as wide as their drawings want at a common height.

/// Splits `avail` px of plotting width among panels that would like `ideal` px each: none gets
/// more than it would like, the rest share what is left evenly.
pub(crate) fn share_widths(ideal: &[f64], avail: f64) -> Vec<f64> {
    let total: f64 = ideal.iter().sum();
    if total <= avail {
        // Everyone fits: spread the spare width so the figure is filled.
        let spare = (avail - total) / ideal.len() as f64;
        return ideal.iter().map(|w| w + spare).collect();
    }
    // The level that the wide ones are cut to: what is left after the narrow ones, shared.
    let mut sorted = ideal.to_vec();
    sorted.sort_by(f64::total_cmp);
    let (mut left, mut open) = (avail, ideal.len());
    let mut level = avail / open as f64;
    for w in sorted {
        if w <= left / open as f64 {
            left -= w;
            open -= 1;
        } else {
            level = left / open as f64;
            break;
        }
    }
    ideal.iter().map(|&w| w.min(level)).collect()
}

/// Where to split a row of panels: after each panel but the last, its plotting width plus
/// `overhead` px (margins and labels), summed and rounded to whole pixels.
pub(crate) fn breakpoints(widths: &[f64], overhead: f64) -> Vec<i32> {
    let mut breaks = Vec::new();
    let mut x = 0.0;
    for w in &widths[..widths.len() - 1] {
        x += w + overhead;
        breaks.push(x.round() as i32);
    }
    breaks
}
