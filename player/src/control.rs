//! What can be asked of a playing player, and the two ways of asking: keys on a terminal
//! (space, →, ↑/↓, q) and lines on a standard input that is not one (`pause`, `resume`,
//! `toggle`, `step [N]`, `rate R`, `faster`, `slower`, `seek S`, `quit`), so a script or a test
//! can drive it.

use std::io::BufRead;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::time::Duration;

/// Each ↑ or ↓ multiplies or divides the rate by this.
pub const RATE_STEP: f64 = 1.1;

/// One request to the player.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Control {
    /// Stop sending until resumed.
    Pause,
    /// Send on from where play stands.
    Resume,
    /// Pause if playing, resume if paused.
    Toggle,
    /// While paused, send the next N samples at once.
    Step(u64),
    /// Play at this rate (above 0).
    Rate(f64),
    /// The rate times [`RATE_STEP`].
    Faster,
    /// The rate over [`RATE_STEP`].
    Slower,
    /// Go to this many seconds after the start of the recording.
    Seek(f64),
    /// End now.
    Quit,
}

impl Control {
    /// A control line: a word and maybe a number; `Err` says what is wrong with it.
    pub fn parse(line: &str) -> Result<Control, String> {
        let mut words = line.split_whitespace();
        let word = words.next().unwrap_or("");
        let arg = words.next();
        if words.next().is_some() {
            return Err(format!("{line:?}: one word and at most one number"));
        }
        let number = |what: &str| -> Result<f64, String> {
            let a = arg.ok_or_else(|| format!("{word} takes {what}"))?;
            match a.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(format!("{word}: {a:?} is not a number")),
            }
        };
        let bare = |c: Control| match arg {
            None => Ok(c),
            Some(a) => Err(format!("{word} takes no argument, not {a:?}")),
        };
        match word {
            "pause" => bare(Control::Pause),
            "resume" | "play" => bare(Control::Resume),
            "toggle" => bare(Control::Toggle),
            "faster" => bare(Control::Faster),
            "slower" => bare(Control::Slower),
            "quit" => bare(Control::Quit),
            "step" => match arg {
                None => Ok(Control::Step(1)),
                Some(a) => match a.parse::<u64>() {
                    Ok(n) if n > 0 => Ok(Control::Step(n)),
                    _ => Err(format!("step: {a:?} is not a count above 0")),
                },
            },
            "rate" => match number("a rate")? {
                r if r > 0.0 && r <= crate::MAX_RATE => Ok(Control::Rate(r)),
                r => Err(format!("rate: {r} is not in (0, {}]", crate::MAX_RATE)),
            },
            "seek" => match number("seconds")? {
                s if s >= 0.0 => Ok(Control::Seek(s)),
                s => Err(format!("seek: {s} s is before the start")),
            },
            _ => Err(format!(
                "{word:?}: not a control (pause, resume, toggle, step [N], rate R, faster, slower, seek S, quit)"
            )),
        }
    }
}

/// Where the controls come from; dropping it puts a terminal back as it was.
pub struct Controls {
    rx: Receiver<Control>,
    raw: bool,
}

impl Controls {
    /// Keys when standard input is a terminal (raw mode, restored on drop), else lines of
    /// standard input; a line that is no control is said on standard error and skipped.
    pub fn start() -> Controls {
        let (tx, rx) = channel();
        let raw = std::io::IsTerminal::is_terminal(&std::io::stdin())
            && crossterm::terminal::enable_raw_mode().is_ok();
        match raw {
            true => std::thread::spawn(move || keys(tx)),
            false => std::thread::spawn(move || lines(tx)),
        };
        Controls { rx, raw }
    }

    /// The next control, waiting at most `d`.
    pub fn next(&self, d: Duration) -> Option<Control> {
        match d.is_zero() {
            true => self.rx.try_recv().ok(),
            false => self.rx.recv_timeout(d).ok(),
        }
    }

    /// Whether keys are read (a terminal in raw mode).
    pub fn keys(&self) -> bool {
        self.raw
    }
}

impl Drop for Controls {
    fn drop(&mut self) {
        if self.raw {
            let _ = crossterm::terminal::disable_raw_mode();
        }
    }
}

fn lines(tx: Sender<Control>) {
    for line in std::io::stdin().lock().lines() {
        let Ok(line) = line else { return };
        if line.trim().is_empty() {
            continue;
        }
        match Control::parse(&line) {
            Ok(c) => {
                if tx.send(c).is_err() {
                    return;
                }
            }
            Err(e) => eprintln!("play: {e}"),
        }
    }
}

fn keys(tx: Sender<Control>) {
    use crossterm::event::{read, Event, KeyCode, KeyEventKind, KeyModifiers};
    while let Ok(event) = read() {
        let Event::Key(k) = event else { continue };
        if k.kind != KeyEventKind::Press {
            continue;
        }
        let c = match k.code {
            KeyCode::Char(' ') => Control::Toggle,
            KeyCode::Right => Control::Step(1),
            KeyCode::Up => Control::Faster,
            KeyCode::Down => Control::Slower,
            KeyCode::Char('q') | KeyCode::Esc => Control::Quit,
            // Raw mode turns Ctrl-C into a key: it ends the player as SIGINT would.
            KeyCode::Char('c') if k.modifiers.contains(KeyModifiers::CONTROL) => Control::Quit,
            _ => continue,
        };
        if tx.send(c).is_err() {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_lines_parse_or_say_why_not() {
        assert_eq!(Control::parse("pause"), Ok(Control::Pause));
        assert_eq!(Control::parse(" step "), Ok(Control::Step(1)));
        assert_eq!(Control::parse("step 25"), Ok(Control::Step(25)));
        assert_eq!(Control::parse("rate 0.5"), Ok(Control::Rate(0.5)));
        assert_eq!(Control::parse("seek 12.5"), Ok(Control::Seek(12.5)));
        assert!(Control::parse("step 0").unwrap_err().contains("above 0"));
        assert!(Control::parse("rate -1").unwrap_err().contains("not in"));
        assert!(Control::parse("rate nan")
            .unwrap_err()
            .contains("not a number"));
        assert!(Control::parse("seek")
            .unwrap_err()
            .contains("takes seconds"));
        assert!(Control::parse("pause 3")
            .unwrap_err()
            .contains("no argument"));
        assert!(Control::parse("jump")
            .unwrap_err()
            .contains("not a control"));
    }
}
