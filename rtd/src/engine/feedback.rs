//! What one joint's boards last reported: the resolver's angle word, fault register and velocity, the motor
//! board's state, fault bits, measured current and health, when each arrived, and whether this cycle's frames came.
//!
//! A CiA 402 drive's TPDO1 stands where the resolver sample does (the position of the cycle, and its torque
//! actual as the measured current) and its TPDO2 where the motor status does (the velocity).
//!
//! It records; it does not judge. The detectors (`super::detect`) decide what a silence, a fault bit or a
//! missing frame means, and the multi-turn position lives in [`super::multiturn::PositionTracker`].

use rtd_can::protocol::{MotorFaults, MotorHealth, MotorState, MotorStatus, ResolverFaults, ResolverSample};
use rtd_time::Nanos;

/// One joint's latest feedback.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Feedback {
    /// A resolver sample arrived in this cycle's window.
    pub resolver_fresh: bool,
    /// A motor status arrived in this cycle's window.
    pub motor_fresh: bool,
    pub last_resolver_at: Option<Nanos>,
    pub last_motor_at: Option<Nanos>,
    last_resolver_counter: Option<u8>,
    last_motor_counter: Option<u8>,
    pub resolver_faults: ResolverFaults,
    pub motor_faults: MotorFaults,
    pub motor_state: MotorState,
    /// Joint velocity from the resolver's velocity word, rad/s.
    pub velocity_rad_s: f64,
    pub iq_measured_a: f64,
    pub temperature_c: f32,
    /// DC bus voltage of the last health frame, V (`None` before the first).
    pub vbus_v: Option<f32>,
}

impl Feedback {
    /// Nothing received yet.
    pub(super) const fn new() -> Self {
        Self {
            resolver_fresh: false,
            motor_fresh: false,
            last_resolver_at: None,
            last_motor_at: None,
            last_resolver_counter: None,
            last_motor_counter: None,
            resolver_faults: ResolverFaults::empty(),
            motor_faults: MotorFaults::empty(),
            motor_state: MotorState::Disabled,
            velocity_rad_s: 0.0,
            iq_measured_a: 0.0,
            temperature_c: 0.0,
            vbus_v: None,
        }
    }

    /// A new cycle: nothing of it has arrived yet.
    pub(super) fn begin_cycle(&mut self) {
        self.resolver_fresh = false;
        self.motor_fresh = false;
    }

    /// Expected frames of this cycle not yet received.
    pub(super) fn missing(&self) -> usize {
        usize::from(!self.resolver_fresh) + usize::from(!self.motor_fresh)
    }

    /// A resolver sample at `now` (`late`: it missed the previous window); the joint's velocity through
    /// `gear_ratio`. Returns true if its rolling counter skipped.
    pub(super) fn on_resolver(
        &mut self,
        now: Nanos,
        sample: &ResolverSample,
        late: bool,
        gear_ratio: f64,
    ) -> bool {
        let skipped = skipped(self.last_resolver_counter, sample.counter);
        self.last_resolver_counter = Some(sample.counter);
        self.resolver_fresh |= !late;
        self.last_resolver_at = Some(now);
        self.resolver_faults = sample.faults;
        self.velocity_rad_s = sample.velocity_rad_s() / gear_ratio;
        skipped
    }

    /// A motor status at `now`. Returns true if its rolling counter skipped.
    pub(super) fn on_motor_status(&mut self, now: Nanos, status: &MotorStatus, late: bool) -> bool {
        let skipped = skipped(self.last_motor_counter, status.counter);
        self.last_motor_counter = Some(status.counter);
        self.motor_fresh |= !late;
        self.last_motor_at = Some(now);
        self.motor_faults = status.faults;
        self.motor_state = status.state;
        self.iq_measured_a = f64::from(status.iq_a);
        skipped
    }

    /// A CiA 402 drive's TPDO1 (statusword, position and torque actual) at `now`: the position feedback of the
    /// cycle, and the torque actual as a current, A.
    pub(super) fn on_drive_position(&mut self, now: Nanos, late: bool, current_a: f64) {
        self.resolver_fresh |= !late;
        self.last_resolver_at = Some(now);
        self.iq_measured_a = current_a;
    }

    /// A CiA 402 drive's TPDO2 (velocity actual) at `now`: the joint's velocity, rad/s.
    pub(super) fn on_drive_velocity(&mut self, now: Nanos, late: bool, velocity_rad_s: f64) {
        self.motor_fresh |= !late;
        self.last_motor_at = Some(now);
        self.velocity_rad_s = velocity_rad_s;
    }

    /// A motor health frame.
    pub(super) fn on_motor_health(&mut self, health: &MotorHealth) {
        self.temperature_c = health.temperature_c;
        self.vbus_v = Some(health.vbus_v);
    }
}

fn skipped(last: Option<u8>, counter: u8) -> bool {
    last.is_some_and(|prev| counter != prev.wrapping_add(1))
}
