//! When each recorded sample is due: the recording's publish times, scaled by the rate, from an
//! anchor that pausing, stepping, seeking and a change of rate move. Pure arithmetic on
//! nanoseconds, so it is tested without a clock.

/// The play clock: `due(p) = anchor_wall + (p − anchor_rec) / rate`, times in ns (the wall
/// side on any monotonic axis, the recorded side on the recording's wall clock).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlayClock {
    rate: f64,
    anchor: Option<(i64, i64)>,
}

impl PlayClock {
    /// A clock at `rate` (recorded seconds per second of play, above 0), not yet anchored.
    pub fn new(rate: f64) -> PlayClock {
        PlayClock { rate, anchor: None }
    }

    /// The rate.
    pub fn rate(&self) -> f64 {
        self.rate
    }

    /// Whether it is anchored (a sample has set where play stands).
    pub fn anchored(&self) -> bool {
        self.anchor.is_some()
    }

    /// Play stands at recorded time `rec` at wall time `wall`: the next sample is due by it.
    pub fn anchor(&mut self, wall: i64, rec: i64) {
        self.anchor = Some((wall, rec));
    }

    /// Forgets the anchor: the next sample sets it (after a pause, a step, a seek or a loop).
    pub fn unanchor(&mut self) {
        self.anchor = None;
    }

    /// When the sample recorded at `rec` is due (wall ns); anchors the clock there if it is not.
    pub fn due(&mut self, wall_now: i64, rec: i64) -> i64 {
        let (wall, at) = *self.anchor.get_or_insert((wall_now, rec));
        wall + ((rec - at) as f64 / self.rate).round() as i64
    }

    /// Changes the rate at wall time `now`, keeping the recorded time play stands at then.
    pub fn set_rate(&mut self, now: i64, rate: f64) {
        if let Some((wall, at)) = self.anchor {
            let standing = at + ((now - wall) as f64 * self.rate).round() as i64;
            self.anchor = Some((now, standing));
        }
        self.rate = rate;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_are_due_at_their_recorded_spacing_over_the_rate() {
        let mut c = PlayClock::new(2.0);
        assert_eq!(c.due(1_000, 50_000), 1_000);
        assert_eq!(c.due(1_000, 52_000), 2_000);
        assert_eq!(c.due(9_999, 60_000), 6_000);
    }

    #[test]
    fn a_new_rate_keeps_where_play_stands() {
        let mut c = PlayClock::new(1.0);
        c.anchor(0, 100);
        // At wall 10 play stands at 110; from there, a quarter as fast.
        c.set_rate(10, 0.25);
        assert_eq!(c.due(10, 110), 10);
        assert_eq!(c.due(10, 111), 14);
        c.unanchor();
        assert!(!c.anchored());
        assert_eq!(c.due(500, 111), 500);
    }
}
