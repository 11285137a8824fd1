//! A bench's progress on stderr: one line redrawn on a terminal, else one
//! line per item (which a parent reads back from its children,
//! [`crate::children`]).
use std::io::{IsTerminal, Write};

/// Progress on stderr: one line redrawn on a terminal, else one per item.
pub struct Progress {
    done: usize,
    total: usize,
    tty: bool,
    t0: std::time::Instant,
}

/// Between a progress line's figures and the item it names.
const ITEM: &str = "s: ";

impl Progress {
    pub fn new(total: usize) -> Self {
        Self {
            done: 0,
            total,
            tty: std::io::stderr().is_terminal(),
            t0: std::time::Instant::now(),
        }
    }
    /// The item a progress line names (a child's, read by its parent).
    pub fn item(line: &str) -> Option<&str> {
        let (bar, rest) = line.strip_prefix('[')?.split_once("] ")?;
        let is_bar = bar.chars().all(|c| c == '#' || c == '.');
        is_bar.then(|| rest.split_once(ITEM).map(|(_, what)| what))?
    }

    pub fn step(&mut self, what: &str) {
        self.done += 1;
        let line = self.line(what);
        let mut e = std::io::stderr();
        if self.tty {
            let _ = write!(e, "\r{line:<90}");
            if self.done == self.total {
                let _ = writeln!(e);
            }
        } else {
            let _ = writeln!(e, "{line}");
        }
    }

    /// The bar, the count, the time and the ETA, and `what` ran last.
    fn line(&self, what: &str) -> String {
        let width = 30;
        let fill = width * self.done.min(self.total) / self.total.max(1);
        let elapsed = self.t0.elapsed().as_secs_f64();
        // The time left at the mean pace so far.
        let eta = elapsed / self.done as f64 * self.total.saturating_sub(self.done) as f64;
        format!(
            "[{}{}] {}/{} {elapsed:>5.1}s, ETA {:.0}{ITEM}{what}",
            "#".repeat(fill),
            ".".repeat(width - fill),
            self.done,
            self.total,
            eta
        )
    }
}

#[cfg(test)]
mod tests {
    use super::Progress;

    #[test]
    fn a_progress_line_gives_back_the_item_it_names() {
        let mut p = Progress::new(80);
        p.done = 12;
        let what = "mass:0.2 trial 3 Closed";
        let line = p.line(what);
        assert!(
            line.starts_with("[####") && line.contains(" 12/80 "),
            "{line}"
        );
        assert_eq!(Progress::item(&line), Some(what));
        // A child's other stderr lines are not progress.
        assert_eq!(Progress::item("Error: cell d1:5: infeasible"), None);
        assert_eq!(Progress::item("[ipopt] 5s: x"), None);
    }
}
