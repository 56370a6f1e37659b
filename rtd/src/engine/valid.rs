//! [`EngineSettings::validate`]: every rule the engine relies on, checked once, in one place; every violation
//! is reported with its field path ([`FieldPath`]), and what passes is a [`ValidSettings`], the only thing
//! [`super::Engine::new`] takes (so building an engine cannot fail on a rule).
//!
//! Each rule is its owner's: the speed margin is the multi-turn count's ([`multiturn::check_velocity_limit`]),
//! the model's physics rtd-model's, discretization and the observer's bound rtd-control's (through
//! [`JointLoop::new`], whose built loop the validated settings keep), node ids rtd-can's. This module only
//! walks the settings, asks each owner and collects the answers. The configuration maps each path to its TOML
//! key and the fix (`rtd::config`); it does not know the engine's rules.

use core::fmt;
use core::time::Duration;

use rtd_can::protocol::{MessageKind, NodeId};
use rtd_ipc_types::{MAX_BUSES, MAX_JOINTS};

use super::bus::BusSlot;
use super::cia402::Cia402Problem;
use super::joint::{JointLoop, LoopBuildError};
use super::multiturn;
use super::settings::{EngineSettings, JointSettings};
use super::timing::{OverrunBudget, TimingMonitor};

/// Where a rule is broken: a field of [`EngineSettings`], or of one of its joints.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FieldPath {
    /// `joints` (their number).
    Joints,
    /// `period`.
    Period,
    /// `rx_window`.
    RxWindow,
    /// `overrun_budget.max_overruns`.
    OverrunBudget,
    /// `overrun_budget.window`.
    OverrunWindow,
    /// `overrun_budget.max_stalled`.
    OverrunStall,
    /// `joints[index].<field>`.
    Joint {
        /// Index into `joints`.
        index: usize,
        /// The field.
        field: JointField,
    },
}

/// A field of [`JointSettings`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointField {
    /// `bus`.
    Bus,
    /// `resolver_node`.
    ResolverNode,
    /// `motor_node`.
    MotorNode,
    /// `model.gear_ratio`.
    GearRatio,
    /// `model` (the feedforward's nominal model as a whole).
    Model,
    /// `resolver_offset_rad`.
    ResolverOffset,
    /// `limits.position_min_rad` / `limits.position_max_rad`.
    PositionLimits,
    /// `limits.velocity_rad_s`.
    Velocity,
    /// `limits.acceleration_rad_s2`.
    Acceleration,
    /// `limits.current_a`.
    Current,
    /// `following_error`.
    FollowingError,
    /// `feedback_timeout`.
    FeedbackTimeout,
    /// `command_timeout`.
    CommandTimeout,
    /// `saturation_timeout`.
    SaturationTimeout,
    /// `watchdog_ms`.
    Watchdog,
    /// `controller`.
    Controller,
    /// `observer.bandwidth_rad_s`.
    Observer,
    /// `drive` (a CiA 402 drive's settings).
    Drive,
}

impl JointField {
    /// The field's path inside [`JointSettings`].
    #[must_use]
    pub const fn path(self) -> &'static str {
        match self {
            Self::Bus => "bus",
            Self::ResolverNode => "resolver_node",
            Self::MotorNode => "motor_node",
            Self::GearRatio => "model.gear_ratio",
            Self::Model => "model",
            Self::ResolverOffset => "resolver_offset_rad",
            Self::PositionLimits => "limits.position_min_rad",
            Self::Velocity => "limits.velocity_rad_s",
            Self::Acceleration => "limits.acceleration_rad_s2",
            Self::Current => "limits.current_a",
            Self::FollowingError => "following_error",
            Self::FeedbackTimeout => "feedback_timeout",
            Self::CommandTimeout => "command_timeout",
            Self::SaturationTimeout => "saturation_timeout",
            Self::Watchdog => "watchdog_ms",
            Self::Controller => "controller",
            Self::Observer => "observer.bandwidth_rad_s",
            Self::Drive => "drive",
        }
    }
}

impl fmt::Display for FieldPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Joints => f.write_str("joints"),
            Self::Period => f.write_str("period"),
            Self::RxWindow => f.write_str("rx_window"),
            Self::OverrunBudget => f.write_str("overrun_budget.max_overruns"),
            Self::OverrunWindow => f.write_str("overrun_budget.window"),
            Self::OverrunStall => f.write_str("overrun_budget.max_stalled"),
            Self::Joint { index, field } => write!(f, "joints[{index}].{}", field.path()),
        }
    }
}

/// What is wrong with the field.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Problem {
    /// No joints, or more than `MAX_JOINTS`.
    #[error("joint count {0} is outside 1..={MAX_JOINTS}")]
    JointCount(usize),
    /// The period is zero.
    #[error("the period must be > 0")]
    Timing,
    /// The receive window is zero or not shorter than the period.
    #[error("must be > 0 and < the period ({} us): the frames are awaited inside the cycle", .period.as_micros())]
    RxWindow {
        /// The receive window.
        rx_window: Duration,
        /// The period.
        period: Duration,
    },
    /// The overrun budget is outside `1..TimingMonitor::CAPACITY` overruns.
    #[error("must be within 1..={} overruns (the engine keeps the last {})", TimingMonitor::CAPACITY - 1, TimingMonitor::CAPACITY)]
    OverrunBudget(u32),
    /// The overrun window is zero.
    #[error("must be > 0")]
    OverrunWindow,
    /// The stalled-time budget is zero.
    #[error("must be > 0 (the stalled time a window tolerates)")]
    OverrunStall,
    /// A bus index is `MAX_BUSES` or more.
    #[error("bus index {0} is not below {MAX_BUSES}")]
    BusIndex(usize),
    /// A node id is not 1..=127.
    #[error("is not a CAN node id (1..=127)")]
    NodeId(u8),
    /// A board on the same bus already has the node id.
    #[error("is already used by joint[{joint}].{} on the same bus; node ids must be unique per bus", .field.path())]
    NodeTaken {
        /// The node id.
        node: u8,
        /// The joint that has it.
        joint: usize,
        /// Its field that has it ([`JointField::ResolverNode`] or [`JointField::MotorNode`]).
        field: JointField,
    },
    /// A CiA 402 drive's resolver and motor node ids differ (the drive has one node id for every frame).
    #[error("must equal resolver_node: a CiA 402 drive has one node id for all its frames")]
    DriveNode,
    /// The lower soft limit is not below the upper one.
    #[error("must be < position_max_rad ({max})")]
    LimitsOrder {
        /// `limits.position_min_rad`.
        min: f64,
        /// `limits.position_max_rad`.
        max: f64,
    },
    /// A value is not finite and positive (or min ≥ max, or a duration is zero).
    #[error("is not finite and positive (or min >= max)")]
    NotPositive,
    /// The velocity limit asks the motor for more than the multi-turn count follows with its margin.
    #[error("velocity limit {limit_rad_s} rad/s is above the {max_rad_s} rad/s the multi-turn count follows")]
    TooFast {
        /// The joint's velocity limit, rad/s.
        limit_rad_s: f64,
        /// The fastest limit allowed ([`multiturn::check_velocity_limit`]), rad/s.
        max_rad_s: f64,
    },
    /// A CiA 402 drive's settings break a rule.
    #[error("{0}")]
    Drive(Cia402Problem),
    /// The joint's loop (controller, feedforward model, observer, current limit) cannot be built.
    #[error("{0}")]
    Loop(LoopBuildError),
}

/// One broken rule: where, and what.
#[derive(Clone, Debug, PartialEq)]
pub struct SettingsViolation {
    /// The field.
    pub path: FieldPath,
    /// The rule it breaks.
    pub problem: Problem,
}

impl fmt::Display for SettingsViolation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path, self.problem)
    }
}

/// Every violation of a set of settings ([`EngineSettings::validate`]).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{} engine setting(s) invalid: {}", .0.len(), List(.0))]
pub struct SettingsError(pub Vec<SettingsViolation>);

struct List<'a>(&'a [SettingsViolation]);

impl fmt::Display for List<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, v) in self.0.iter().enumerate() {
            if i > 0 {
                f.write_str("; ")?;
            }
            write!(f, "{v}")?;
        }
        Ok(())
    }
}

/// What validation built for one joint, kept for [`super::Engine::new`].
#[derive(Clone, Debug, PartialEq)]
pub(super) struct ValidJoint {
    pub(super) control: JointLoop,
    pub(super) resolver: NodeId,
    pub(super) motor: NodeId,
}

/// Settings that passed [`EngineSettings::validate`], with the loops built from them. Only validation makes
/// one, so [`super::Engine::new`] cannot fail.
#[derive(Clone, Debug, PartialEq)]
pub struct ValidSettings {
    settings: EngineSettings,
    joints: Vec<ValidJoint>,
}

impl ValidSettings {
    /// The settings.
    #[must_use]
    pub fn settings(&self) -> &EngineSettings {
        &self.settings
    }

    /// The joints' built parts, in the order of [`EngineSettings::joints`].
    pub(super) fn joints(&self) -> &[ValidJoint] {
        &self.joints
    }
}

/// Read access to the settings (no `DerefMut`: changing them means validating again).
impl core::ops::Deref for ValidSettings {
    type Target = EngineSettings;

    fn deref(&self) -> &EngineSettings {
        &self.settings
    }
}

impl EngineSettings {
    /// Checks every rule the engine relies on and builds what it needs (startup: allocates).
    ///
    /// # Errors
    /// [`SettingsError`] with every violation, each at its field.
    pub fn validate(&self) -> Result<ValidSettings, SettingsError> {
        let mut out = Vec::new();
        let n = self.joints.len();
        if n == 0 || n > MAX_JOINTS {
            out.push(SettingsViolation {
                path: FieldPath::Joints,
                problem: Problem::JointCount(n),
            });
        }
        for v in check_timing(self.period, self.rx_window)
            .into_iter()
            .chain(check_overrun_budget(self.overrun_budget))
        {
            out.push(v);
        }
        let mut report = |path, problem| out.push(SettingsViolation { path, problem });
        let period_s = self.period.as_secs_f64();
        let mut buses: Vec<BusSlot> = Vec::new();
        let mut joints = Vec::with_capacity(n);
        for (index, js) in self.joints.iter().enumerate() {
            let mut at = |field, problem| report(FieldPath::Joint { index, field }, problem);
            check_joint(js, period_s, &mut at);
            let nodes = claim_nodes(&mut buses, js, index, &mut at);
            if self.period.is_zero() {
                continue;
            }
            match JointLoop::new(js, period_s) {
                Ok(control) => {
                    if let Some((resolver, motor)) = nodes {
                        joints.push(ValidJoint {
                            control,
                            resolver,
                            motor,
                        });
                    }
                }
                Err(errors) => {
                    for e in errors {
                        let field = match e {
                            LoopBuildError::Discretize(_) => JointField::Controller,
                            LoopBuildError::Model(_) => JointField::Model,
                            LoopBuildError::Observer(_) => JointField::Observer,
                            LoopBuildError::CurrentLimit(_) => JointField::Current,
                        };
                        at(field, Problem::Loop(e));
                    }
                }
            }
        }
        if out.is_empty() {
            Ok(ValidSettings {
                settings: self.clone(),
                joints,
            })
        } else {
            Err(SettingsError(out))
        }
    }
}

/// The per-joint rules on plain numbers.
fn check_joint(js: &JointSettings, period_s: f64, at: &mut impl FnMut(JointField, Problem)) {
    let pos = |x: f64| x.is_finite() && x > 0.0;
    let l = &js.limits;
    let gear_ratio = js.model.gear_ratio;
    if js.bus >= MAX_BUSES {
        at(JointField::Bus, Problem::BusIndex(js.bus));
    }
    if !pos(gear_ratio) {
        at(JointField::GearRatio, Problem::NotPositive);
    }
    if !js.resolver_offset_rad.is_finite() {
        at(JointField::ResolverOffset, Problem::NotPositive);
    }
    if !(l.position_min_rad.is_finite() && l.position_max_rad.is_finite()) {
        at(JointField::PositionLimits, Problem::NotPositive);
    } else if l.position_min_rad >= l.position_max_rad {
        at(
            JointField::PositionLimits,
            Problem::LimitsOrder {
                min: l.position_min_rad,
                max: l.position_max_rad,
            },
        );
    }
    if !pos(l.velocity_rad_s) {
        at(JointField::Velocity, Problem::NotPositive);
    } else if pos(gear_ratio)
        && period_s > 0.0
        // A CiA 402 drive's multi-turn position actual gives the tracker each move whole: no unwrapping margin.
        && js.drive.cia402().is_none()
        && let Err(max_rad_s) = multiturn::check_velocity_limit(l.velocity_rad_s, gear_ratio, period_s)
    {
        at(
            JointField::Velocity,
            Problem::TooFast {
                limit_rad_s: l.velocity_rad_s,
                max_rad_s,
            },
        );
    }
    if !pos(l.acceleration_rad_s2) {
        at(JointField::Acceleration, Problem::NotPositive);
    }
    let fe = &js.following_error;
    if !(pos(fe.floor_rad) && fe.per_speed_s.is_finite() && fe.per_speed_s >= 0.0) {
        at(JointField::FollowingError, Problem::NotPositive);
    }
    for (field, timeout) in [
        (JointField::FeedbackTimeout, js.feedback_timeout),
        (JointField::CommandTimeout, js.command_timeout),
        (JointField::SaturationTimeout, js.saturation_timeout),
    ] {
        if timeout.is_zero() {
            at(field, Problem::NotPositive);
        }
    }
    if js.watchdog_ms == 0 {
        at(JointField::Watchdog, Problem::NotPositive);
    }
    if let Some(d) = js.drive.cia402() {
        d.check(|p| at(JointField::Drive, Problem::Drive(p)));
    }
}

/// Node ids valid (rtd-can's [`NodeId`]) and unique per bus (the bus's claims, as the engine keeps them).
fn claim_nodes(
    buses: &mut Vec<BusSlot>,
    js: &JointSettings,
    index: usize,
    at: &mut impl FnMut(JointField, Problem),
) -> Option<(NodeId, NodeId)> {
    let resolver = NodeId::new(js.resolver_node);
    let motor = NodeId::new(js.motor_node);
    if resolver.is_none() {
        at(JointField::ResolverNode, Problem::NodeId(js.resolver_node));
    }
    if motor.is_none() {
        at(JointField::MotorNode, Problem::NodeId(js.motor_node));
    }
    let (resolver, motor) = (resolver?, motor?);
    if js.bus >= MAX_BUSES {
        return None;
    }
    while buses.len() <= js.bus {
        buses.push(BusSlot::new());
    }
    let bus = buses.get_mut(js.bus)?;
    let joint = u8::try_from(index).ok()?;
    let mut ok = true;
    let holder = |bus: &BusSlot, node: NodeId| {
        [
            (MessageKind::ResolverSample, JointField::ResolverNode),
            (MessageKind::MotorStatus, JointField::MotorNode),
        ]
        .into_iter()
        .find_map(|(k, f)| bus.owner(k, node).map(|j| (j, f)))
    };
    if js.drive.cia402().is_some() {
        // One node id for the drive's every frame: both fields hold it.
        if resolver != motor {
            at(JointField::MotorNode, Problem::DriveNode);
            return None;
        }
        if let Some((joint, field)) = holder(bus, motor) {
            at(
                JointField::MotorNode,
                Problem::NodeTaken {
                    node: js.motor_node,
                    joint,
                    field,
                },
            );
            return None;
        }
        bus.claim(MessageKind::MotorStatus, motor, joint);
        return Some((resolver, motor));
    }
    for (kind, node, raw, field) in [
        (
            MessageKind::ResolverSample,
            resolver,
            js.resolver_node,
            JointField::ResolverNode,
        ),
        (
            MessageKind::MotorStatus,
            motor,
            js.motor_node,
            JointField::MotorNode,
        ),
    ] {
        if let Some((joint, field_of_holder)) = holder(bus, node) {
            at(
                field,
                Problem::NodeTaken {
                    node: raw,
                    joint,
                    field: field_of_holder,
                },
            );
            ok = false;
        } else {
            ok &= bus.claim(kind, node, joint);
        }
    }
    ok.then_some((resolver, motor))
}

/// The engine's timing rule: a period > 0 and a receive window inside it (for [`EngineSettings::validate`]
/// and the configuration, which needs it before its bus budget).
#[must_use]
pub fn check_timing(period: Duration, rx_window: Duration) -> Option<SettingsViolation> {
    if period.is_zero() {
        Some(SettingsViolation {
            path: FieldPath::Period,
            problem: Problem::Timing,
        })
    } else if rx_window.is_zero() || rx_window >= period {
        Some(SettingsViolation {
            path: FieldPath::RxWindow,
            problem: Problem::RxWindow { rx_window, period },
        })
    } else {
        None
    }
}

/// The shortest overrun window in which `max_overruns` + 1 overruns fit at `period`: each takes at least two
/// periods (the late cycle and one skipped). A shorter window never trips the timing fault (the configuration
/// refuses one).
#[must_use]
pub fn shortest_overrun_window(max_overruns: u32, period: Duration) -> Duration {
    period.saturating_mul(max_overruns.saturating_add(1).saturating_mul(2))
}

/// The overrun budget's rules: `1..TimingMonitor::CAPACITY` overruns (the monitor must see one more) and a
/// stalled time > 0 in a window > 0.
#[must_use]
pub fn check_overrun_budget(budget: OverrunBudget) -> Option<SettingsViolation> {
    let n = budget.max_overruns;
    let (path, problem) = if !(1..TimingMonitor::CAPACITY).contains(&usize::try_from(n).unwrap_or(0)) {
        (FieldPath::OverrunBudget, Problem::OverrunBudget(n))
    } else if budget.window.is_zero() {
        (FieldPath::OverrunWindow, Problem::OverrunWindow)
    } else if budget.max_stalled.is_zero() {
        (FieldPath::OverrunStall, Problem::OverrunStall)
    } else {
        return None;
    };
    Some(SettingsViolation { path, problem })
}
