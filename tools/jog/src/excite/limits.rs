//! `jog excite`'s plan checked against the joint's limits from the daemon's info, before anything moves: a
//! refusal names the option, its value and the limit it breaks.
//!
//! What it does not do: check the current (the info carries no model to predict it; the daemon's current limit
//! and saturation fault stay active while the excitation runs).

use rtd_control::excitation::{ExcitationPlan, Part};
use rtd_ipc_types::JointInfo;

/// A plan the joint's limits do not allow (exit 2: bad input on the command line).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{option} {value}: {what} {reached:.4} {unit}, past the joint's {limit_name} {limit:.4} {unit}")]
pub struct LimitError {
    /// The option to change (`--amplitude`, …).
    pub option: &'static str,
    /// Its value.
    pub value: f64,
    /// What the plan reaches (`the excitation reaches position`, …).
    pub what: &'static str,
    /// The value reached.
    pub reached: f64,
    /// The limit's name in the daemon's info.
    pub limit_name: &'static str,
    /// The limit.
    pub limit: f64,
    /// The unit.
    pub unit: &'static str,
}

/// Checks `plan`, started at `start_rad`, against `joint`'s position, velocity and acceleration limits.
///
/// # Errors
/// The first limit the plan breaks, naming the option of the part that breaks it.
pub fn check(plan: &ExcitationPlan, start_rad: f64, joint: &JointInfo) -> Result<(), LimitError> {
    let o = plan.options();
    let parts = [
        (
            Part::Multisine,
            ("--amplitude", o.amplitude_rad),
            ("--band", o.band_high_hz),
        ),
        (
            Part::Sweeps,
            ("--sweep-distance", o.sweep_distance_rad),
            ("--sweep-acceleration", o.sweep_acceleration_rad_s2),
        ),
    ];
    for (part, (pos_option, pos_value), (acc_option, acc_value)) in parts {
        if part == Part::Sweeps && o.sweep_velocity_rad_s <= 0.0 {
            continue;
        }
        let (lo, hi) = plan.range_of(part);
        let err = |what, reached, limit_name, limit, unit| LimitError {
            option: pos_option,
            value: pos_value,
            what,
            reached,
            limit_name,
            limit,
            unit,
        };
        if start_rad + hi > joint.position_max_rad {
            return Err(err(
                "the excitation reaches position",
                start_rad + hi,
                "position_max",
                joint.position_max_rad,
                "rad",
            ));
        }
        if start_rad + lo < joint.position_min_rad {
            return Err(err(
                "the excitation reaches position",
                start_rad + lo,
                "position_min",
                joint.position_min_rad,
                "rad",
            ));
        }
        let peaks = plan.peaks_of(part);
        if peaks.vel > joint.velocity_max_rad_s {
            let (option, value) = match part {
                Part::Sweeps => ("--sweep-velocity", o.sweep_velocity_rad_s),
                _ => (pos_option, pos_value),
            };
            return Err(LimitError {
                option,
                value,
                ..err(
                    "the excitation reaches velocity",
                    peaks.vel,
                    "velocity_max",
                    joint.velocity_max_rad_s,
                    "rad/s",
                )
            });
        }
        if peaks.acc > joint.acceleration_max_rad_s2 {
            return Err(LimitError {
                option: acc_option,
                value: acc_value,
                ..err(
                    "the excitation reaches acceleration",
                    peaks.acc,
                    "acceleration_max",
                    joint.acceleration_max_rad_s2,
                    "rad/s²",
                )
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rtd_control::excitation::ExcitationOptions;

    fn joint() -> JointInfo {
        JointInfo {
            position_min_rad: -10.0,
            position_max_rad: 10.0,
            velocity_max_rad_s: 8.0,
            acceleration_max_rad_s2: 200.0,
            ..JointInfo::ZERO
        }
    }

    fn plan(o: ExcitationOptions) -> ExcitationPlan {
        ExcitationPlan::new(o).unwrap()
    }

    #[test]
    fn the_default_plan_fits_the_sim_wrist_and_each_limit_names_its_option() {
        let d = ExcitationOptions::default();
        assert_eq!(check(&plan(d), 0.0, &joint()), Ok(()));
        let e = check(&plan(d), 9.5, &joint()).unwrap_err();
        assert_eq!(e.option, "--sweep-distance");
        assert_eq!(e.limit_name, "position_max");
        let e = check(&plan(d), -9.8, &joint()).unwrap_err();
        assert_eq!((e.option, e.limit_name), ("--amplitude", "position_min"));
        let e = check(
            &plan(ExcitationOptions {
                sweep_velocity_rad_s: 9.0,
                sweep_distance_rad: 5.0,
                ..d
            }),
            0.0,
            &joint(),
        )
        .unwrap_err();
        assert_eq!(
            (e.option, e.value, e.limit_name),
            ("--sweep-velocity", 9.0, "velocity_max")
        );
        let wide = plan(ExcitationOptions {
            band_high_hz: 40.0,
            ..d
        });
        let acc = wide.peaks_of(Part::Multisine).acc;
        let tight = JointInfo {
            acceleration_max_rad_s2: 0.9 * acc,
            ..joint()
        };
        let e = check(&wide, 0.0, &tight).unwrap_err();
        assert_eq!((e.option, e.limit_name), ("--band", "acceleration_max"));
        assert!(
            e.to_string()
                .starts_with("--band 40: the excitation reaches acceleration "),
            "{e}"
        );
        assert!(e.to_string().contains("past the joint's acceleration_max"), "{e}");
    }
}
