//! Which of the daemon's states cross the tether: every one, every Nth, or those that changed.
//!
//! - `full`: every cycle's state (1 kHz: about 1 Mbit/s for one joint, see [`crate::wire`]);
//! - `every:N`: the states whose `seq` is a multiple of N (so two bridges or a restart pick the same cycles);
//! - `on-change`: a state whose joints differ from the last one sent in anything but the cycle's counters and
//!   timing (`seq`, `t_ns`, lateness, busy time), and at least one every `heartbeat` so a watcher sees that
//!   the link lives. A joint that moves changes every cycle, so on-change is full rate while anything moves.
//!
//! What it does not do: drop states for congestion (Zenoh's `CongestionControl::Drop` does, counted by the
//! topside as `bridge_seq` gaps).

use std::time::{Duration, Instant};

use rtd_ipc_types::{JointState, StateSample};

/// Default heartbeat of `on-change`.
pub const DEFAULT_HEARTBEAT: Duration = Duration::from_secs(1);

/// The policy (parsed from `--rate`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rate {
    /// Every state.
    Full,
    /// States with `seq % n == 0` (n ≥ 1).
    Every(u64),
    /// Changed states, and one at least every `heartbeat`.
    OnChange {
        /// The longest time between two states sent.
        heartbeat: Duration,
    },
}

impl core::str::FromStr for Rate {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "full" => Ok(Self::Full),
            "on-change" => Ok(Self::OnChange {
                heartbeat: DEFAULT_HEARTBEAT,
            }),
            _ => match s.strip_prefix("every:").map(str::parse::<u64>) {
                Some(Ok(n)) if n >= 1 => Ok(Self::Every(n)),
                _ => Err(format!(
                    "'{s}' is no rate: use full, every:N (N >= 1, e.g. every:10 for 100 Hz at 1 kHz) or on-change"
                )),
            },
        }
    }
}

impl core::fmt::Display for Rate {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Full => f.write_str("full"),
            Self::Every(n) => write!(f, "every:{n}"),
            Self::OnChange { .. } => f.write_str("on-change"),
        }
    }
}

/// The policy with what it remembers.
#[derive(Debug)]
pub struct Gate {
    rate: Rate,
    last: Option<(StateSample, Instant)>,
}

fn same_joint(a: &JointState, b: &JointState) -> bool {
    let (mut a, mut b) = (*a, *b);
    a.seq = 0;
    a.t_ns = 0;
    b.seq = 0;
    b.t_ns = 0;
    // Bitwise, so that NaN equals NaN and -0.0 differs from 0.0: a change is any different bit.
    let bits = |j: &JointState| {
        [
            j.position_rad,
            j.velocity_rad_s,
            j.setpoint_position_rad,
            j.setpoint_velocity_rad_s,
            j.iq_command_a,
            j.iq_measured_a,
            j.following_error_rad,
        ]
        .map(f64::to_bits)
    };
    bits(&a) == bits(&b)
        && a.faults == b.faults
        && a.warnings == b.warnings
        && a.mode() == b.mode()
        && a.motion() == b.motion()
        && a.homed() == b.homed()
}

impl Gate {
    /// A gate applying `rate`.
    pub fn new(rate: Rate) -> Self {
        Self { rate, last: None }
    }

    /// The policy.
    pub fn rate(&self) -> Rate {
        self.rate
    }

    /// Whether `sample`, arriving at `now`, is sent.
    pub fn admit(&mut self, sample: &StateSample, now: Instant) -> bool {
        match self.rate {
            Rate::Full => true,
            Rate::Every(n) => sample.seq.is_multiple_of(n),
            Rate::OnChange { heartbeat } => {
                let send = match &self.last {
                    None => true,
                    Some((last, at)) => {
                        now.duration_since(*at) >= heartbeat
                            || last.joint_count != sample.joint_count
                            || !last
                                .joints()
                                .iter()
                                .zip(sample.joints())
                                .all(|(a, b)| same_joint(a, b))
                    }
                };
                if send {
                    self.last = Some((*sample, now));
                }
                send
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(seq: u64, position: f64) -> StateSample {
        let mut s = StateSample::ZERO;
        s.seq = seq;
        s.t_ns = seq * 1_000_000;
        s.joint_count = 1;
        s.joints[0].seq = seq;
        s.joints[0].position_rad = position;
        s
    }

    #[test]
    fn rates_parse_and_print() {
        assert_eq!("full".parse(), Ok(Rate::Full));
        assert_eq!("every:10".parse(), Ok(Rate::Every(10)));
        assert!("every:0".parse::<Rate>().is_err());
        assert!("fast".parse::<Rate>().unwrap_err().contains("every:N"));
        assert_eq!(Rate::Every(4).to_string(), "every:4");
    }

    #[test]
    fn decimation_keeps_every_nth_cycle() {
        let mut g = Gate::new(Rate::Every(10));
        let now = Instant::now();
        let sent: Vec<u64> = (1..=35).filter(|&s| g.admit(&state(s, 0.0), now)).collect();
        assert_eq!(sent, [10, 20, 30]);
    }

    #[test]
    fn on_change_sends_changes_and_the_heartbeat_only() {
        let heartbeat = Duration::from_millis(100);
        let mut g = Gate::new(Rate::OnChange { heartbeat });
        let t0 = Instant::now();
        let ms = |n| t0 + Duration::from_millis(n);
        assert!(g.admit(&state(1, 1.0), ms(0)), "the first");
        assert!(!g.admit(&state(2, 1.0), ms(1)), "only seq and time changed");
        assert!(g.admit(&state(3, 1.5), ms(2)), "the position changed");
        assert!(!g.admit(&state(4, 1.5), ms(50)));
        assert!(g.admit(&state(5, 1.5), ms(102)), "heartbeat");
        let mut moved = state(6, 1.5);
        moved.joints[0].set_homed(true);
        assert!(g.admit(&moved, ms(103)), "homed changed");
    }
}
