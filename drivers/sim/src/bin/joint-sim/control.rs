//! Run-time fault control of `joint-sim` through its standard input (`--control-stdin`).
//!
//! One command per line, applied to every joint's [`FaultKnobs`] within a millisecond:
//!
//! | line                  | effect                                                         |
//! |-----------------------|----------------------------------------------------------------|
//! | `silent`              | both boards stop sending (every reply is lost)                 |
//! | `drop-every N`        | drop every N-th frame a joint sends (0 = off)                  |
//! | `drop-probability P`  | drop each frame with probability P, 0..=1                      |
//! | `corrupt-every N`     | corrupt the CRC of every N-th frame (0 = off)                  |
//! | `reply-delay-us N`    | delay every reply by N µs                                      |
//! | `normal`              | back to the knobs joint-sim started with                       |
//!
//! Blank lines and lines starting with `#` are ignored; a bad line is reported on stderr and ignored.
//! This lets a test run a move on a healthy link and then inject loss or delay into the same simulated
//! plant, without restarting it. It deliberately offers only the transmit-side knobs: board faults are
//! set at start (`[joint.faults]` in the file).

use rtd_joint_sim::FaultKnobs;
use std::io::BufRead;
use std::sync::mpsc::{Receiver, Sender, channel};

/// One parsed control line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ControlCommand {
    /// Both boards stop sending.
    Silent,
    /// Drop every n-th frame (0 = off).
    DropEvery(u32),
    /// Drop each frame with this probability.
    DropProbability(f64),
    /// Corrupt the CRC of every n-th frame (0 = off).
    CorruptEvery(u32),
    /// Extra reply delay, µs.
    ReplyDelayUs(u64),
    /// The start-up knobs again.
    Normal,
}

/// Why a control line was refused.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ControlError {
    /// The first word is not a command.
    #[error(
        "unknown command {0:?} (silent, drop-every N, drop-probability P, corrupt-every N, reply-delay-us N, normal)"
    )]
    Unknown(String),
    /// The command takes no argument, or needs exactly one.
    #[error("{0}: wrong number of arguments")]
    Arity(&'static str),
    /// The argument is not a number in range.
    #[error("{command}: bad argument {arg:?}")]
    Argument {
        /// The command.
        command: &'static str,
        /// What was given.
        arg: String,
    },
}

impl ControlCommand {
    /// Parses one line; `Ok(None)` for blank and comment lines.
    ///
    /// # Errors
    /// [`ControlError`] for anything else that is not a command.
    pub fn parse(line: &str) -> Result<Option<ControlCommand>, ControlError> {
        let mut words = line.split_whitespace();
        let Some(word) = words.next() else { return Ok(None) };
        if word.starts_with('#') {
            return Ok(None);
        }
        let arg = words.next();
        if words.next().is_some() {
            return Err(ControlError::Arity(static_name(word)));
        }
        let cmd = match (word, arg) {
            ("silent", None) => ControlCommand::Silent,
            ("normal", None) => ControlCommand::Normal,
            ("drop-every", Some(a)) => ControlCommand::DropEvery(number("drop-every", a)?),
            ("corrupt-every", Some(a)) => ControlCommand::CorruptEvery(number("corrupt-every", a)?),
            ("reply-delay-us", Some(a)) => ControlCommand::ReplyDelayUs(number("reply-delay-us", a)?),
            ("drop-probability", Some(a)) => {
                let p: f64 = number("drop-probability", a)?;
                if !(0.0..=1.0).contains(&p) {
                    return Err(ControlError::Argument {
                        command: "drop-probability",
                        arg: a.to_owned(),
                    });
                }
                ControlCommand::DropProbability(p)
            }
            (
                "silent" | "normal" | "drop-every" | "corrupt-every" | "reply-delay-us" | "drop-probability",
                _,
            ) => {
                return Err(ControlError::Arity(static_name(word)));
            }
            _ => return Err(ControlError::Unknown(word.to_owned())),
        };
        Ok(Some(cmd))
    }

    /// The knobs after this command, given the current ones and those joint-sim started with.
    #[must_use]
    pub fn apply(self, current: FaultKnobs, start: FaultKnobs) -> FaultKnobs {
        match self {
            ControlCommand::Silent => FaultKnobs {
                resolver_silent: true,
                motor_silent: true,
                ..current
            },
            ControlCommand::DropEvery(n) => FaultKnobs {
                drop_every_nth: n,
                ..current
            },
            ControlCommand::DropProbability(p) => FaultKnobs {
                drop_probability: p,
                ..current
            },
            ControlCommand::CorruptEvery(n) => FaultKnobs {
                corrupt_every_nth: n,
                ..current
            },
            ControlCommand::ReplyDelayUs(us) => FaultKnobs {
                reply_delay_ns: us.saturating_mul(1000),
                ..current
            },
            ControlCommand::Normal => start,
        }
    }
}

fn static_name(word: &str) -> &'static str {
    [
        "silent",
        "normal",
        "drop-every",
        "corrupt-every",
        "reply-delay-us",
        "drop-probability",
    ]
    .into_iter()
    .find(|n| *n == word)
    .unwrap_or("command")
}

fn number<T: std::str::FromStr>(command: &'static str, arg: &str) -> Result<T, ControlError> {
    arg.parse().map_err(|_| ControlError::Argument {
        command,
        arg: arg.to_owned(),
    })
}

/// Reads standard input on a thread of its own and hands every valid command to the receiver. The
/// thread ends at end of input (the receiver then just never yields again).
pub fn spawn_stdin_reader() -> std::io::Result<Receiver<ControlCommand>> {
    let (tx, rx) = channel();
    std::thread::Builder::new()
        .name("joint-sim-control".into())
        .spawn(move || read_lines(std::io::stdin().lock(), &tx))?;
    Ok(rx)
}

fn read_lines(input: impl BufRead, tx: &Sender<ControlCommand>) {
    for line in input.lines() {
        let Ok(line) = line else { return };
        match ControlCommand::parse(&line) {
            Ok(Some(cmd)) => {
                rtd_cli_support::errln!("joint-sim: control: {}", line.trim());
                if tx.send(cmd).is_err() {
                    return;
                }
            }
            Ok(None) => {}
            Err(e) => rtd_cli_support::errln!("joint-sim: control: {e}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_parse_to_commands() {
        assert_eq!(ControlCommand::parse("silent"), Ok(Some(ControlCommand::Silent)));
        assert_eq!(
            ControlCommand::parse("  drop-every 3 "),
            Ok(Some(ControlCommand::DropEvery(3)))
        );
        assert_eq!(
            ControlCommand::parse("reply-delay-us 2500"),
            Ok(Some(ControlCommand::ReplyDelayUs(2500)))
        );
        assert_eq!(
            ControlCommand::parse("drop-probability 0.25"),
            Ok(Some(ControlCommand::DropProbability(0.25)))
        );
        assert_eq!(ControlCommand::parse(""), Ok(None));
        assert_eq!(ControlCommand::parse("# a comment"), Ok(None));
        assert!(matches!(
            ControlCommand::parse("explode"),
            Err(ControlError::Unknown(_))
        ));
        assert_eq!(
            ControlCommand::parse("silent now"),
            Err(ControlError::Arity("silent"))
        );
        assert_eq!(
            ControlCommand::parse("drop-every"),
            Err(ControlError::Arity("drop-every"))
        );
        assert!(matches!(
            ControlCommand::parse("drop-every -1"),
            Err(ControlError::Argument {
                command: "drop-every",
                ..
            })
        ));
        assert!(matches!(
            ControlCommand::parse("drop-probability 1.5"),
            Err(ControlError::Argument { .. })
        ));
    }

    #[test]
    fn commands_change_only_their_knob_and_normal_restores_the_start() {
        let start = FaultKnobs {
            drop_every_nth: 7,
            ..FaultKnobs::default()
        };
        let silent = ControlCommand::Silent.apply(start, start);
        assert!(silent.resolver_silent && silent.motor_silent);
        assert_eq!(silent.drop_every_nth, 7);
        let delayed = ControlCommand::ReplyDelayUs(40).apply(silent, start);
        assert_eq!(delayed.reply_delay_ns, 40_000);
        assert!(delayed.resolver_silent);
        assert_eq!(ControlCommand::Normal.apply(delayed, start), start);
    }

    #[test]
    fn the_reader_forwards_valid_lines_and_skips_bad_ones() {
        let (tx, rx) = channel();
        read_lines("drop-every 2\nbogus\n\ncorrupt-every 5\n".as_bytes(), &tx);
        let got: Vec<_> = rx.try_iter().collect();
        assert_eq!(
            got,
            [ControlCommand::DropEvery(2), ControlCommand::CorruptEvery(5)]
        );
    }
}
