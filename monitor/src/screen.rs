//! The terminal the view draws on: the alternate screen in raw mode, the keys that end the
//! monitor, and putting the terminal back however the monitor ends (normally, on an error, or
//! in a panic).

use std::io::{self, Stdout};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Once;
use std::time::Duration;

use ratatui::backend::CrosstermBackend;
use ratatui::crossterm::event::{self, Event, KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use ratatui::crossterm::terminal::{
    disable_raw_mode, enable_raw_mode, EnterAlternateScreen, LeaveAlternateScreen,
};
use ratatui::crossterm::{cursor, execute};
use ratatui::Terminal;

use crate::view::{self, ViewModel};

/// Whether the terminal is in raw mode on the alternate screen (at most one [`Screen`] at a
/// time), so that restoring happens once, whoever gets there first: the drop or the panic hook.
static ACTIVE: AtomicBool = AtomicBool::new(false);
static PANIC_HOOK: Once = Once::new();

/// The full-screen view on stdout. Dropping it puts the terminal back.
pub(crate) struct Screen {
    terminal: Terminal<CrosstermBackend<Stdout>>,
}

impl Screen {
    /// Switches stdout to the alternate screen in raw mode, cursor hidden. On failure the
    /// terminal is left as it was.
    pub(crate) fn enter() -> io::Result<Screen> {
        if ACTIVE.swap(true, Ordering::SeqCst) {
            return Err(io::Error::other("the terminal view is already open"));
        }
        PANIC_HOOK.call_once(|| {
            let previous = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                // First the terminal, so the panic's message is readable.
                restore();
                previous(info);
            }));
        });
        let opened = (|| {
            enable_raw_mode()?;
            execute!(io::stdout(), EnterAlternateScreen, cursor::Hide)?;
            Terminal::new(CrosstermBackend::new(io::stdout()))
        })();
        match opened {
            Ok(terminal) => Ok(Screen { terminal }),
            Err(e) => {
                restore();
                Err(e)
            }
        }
    }

    /// Draws `vm` (only the cells that changed since the last draw are written).
    pub(crate) fn draw(&mut self, vm: &ViewModel) -> io::Result<()> {
        self.terminal.draw(|f| view::render(f, vm)).map(|_| ())
    }

    /// Reads the pending keys without waiting; whether one of them asks to quit (`q`, `Esc`,
    /// Ctrl-C: in raw mode Ctrl-C is a key, not SIGINT).
    pub(crate) fn quit_requested(&mut self) -> io::Result<bool> {
        while event::poll(Duration::ZERO)? {
            if let Event::Key(key) = event::read()? {
                if is_quit(key) {
                    return Ok(true);
                }
            }
        }
        Ok(false)
    }
}

impl Drop for Screen {
    fn drop(&mut self) {
        restore();
    }
}

/// Leaves the alternate screen, ends raw mode and shows the cursor, if a [`Screen`] is open.
/// Errors are ignored: there is nothing left to report them on.
fn restore() {
    if ACTIVE.swap(false, Ordering::SeqCst) {
        let _ = disable_raw_mode();
        let _ = execute!(io::stdout(), LeaveAlternateScreen, cursor::Show);
    }
}

/// `q`, `Esc` or Ctrl-C, pressed (not released).
fn is_quit(key: KeyEvent) -> bool {
    if key.kind != KeyEventKind::Press {
        return false;
    }
    match key.code {
        KeyCode::Char('q') | KeyCode::Char('Q') | KeyCode::Esc => true,
        KeyCode::Char('c') => key.modifiers.contains(KeyModifiers::CONTROL),
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn q_esc_and_ctrl_c_quit_other_keys_do_not() {
        let press = |code, modifiers| KeyEvent::new(code, modifiers);
        assert!(is_quit(press(KeyCode::Char('q'), KeyModifiers::NONE)));
        assert!(is_quit(press(KeyCode::Esc, KeyModifiers::NONE)));
        assert!(is_quit(press(KeyCode::Char('c'), KeyModifiers::CONTROL)));
        assert!(!is_quit(press(KeyCode::Char('c'), KeyModifiers::NONE)));
        assert!(!is_quit(press(KeyCode::Char('x'), KeyModifiers::NONE)));
        assert!(!is_quit(press(KeyCode::Enter, KeyModifiers::NONE)));
        let mut released = press(KeyCode::Char('q'), KeyModifiers::NONE);
        released.kind = KeyEventKind::Release;
        assert!(!is_quit(released));
    }
}
