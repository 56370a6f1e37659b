use rtd_ipc_types::FixedStr;

use super::*;
use crate::msg::{Duration, JointTrajectoryPoint, Time};

/// Two joints: "wrist" (±3 rad, 2 rad/s, 10 rad/s²) and "elbow" (0..1 rad, 1 rad/s, 5 rad/s²), 1 kHz.
fn info() -> DaemonInfo {
    let mut info = DaemonInfo::EMPTY;
    info.period_ns = 1_000_000;
    info.joint_count = 2;
    for (i, (name, lo, hi, v, a)) in [("wrist", -3.0, 3.0, 2.0, 10.0), ("elbow", 0.0, 1.0, 1.0, 5.0)]
        .into_iter()
        .enumerate()
    {
        let j = &mut info.joints[i];
        j.name = FixedStr::new(name).unwrap();
        (
            j.position_min_rad,
            j.position_max_rad,
            j.velocity_max_rad_s,
            j.acceleration_max_rad_s2,
        ) = (lo, hi, v, a);
        j.following_error_min_rad = 0.05;
    }
    info
}

fn state(wrist: f64, elbow: f64) -> StateSample {
    let mut s = StateSample::ZERO;
    s.joint_count = 2;
    s.joints[0].setpoint_position_rad = wrist;
    s.joints[1].setpoint_position_rad = elbow;
    s
}

fn at(t: f64) -> Duration {
    Duration {
        sec: t.floor() as i32,
        nanosec: ((t - t.floor()) * 1e9).round() as u32,
    }
}

fn point(t: f64, pos: &[f64], vel: &[f64]) -> JointTrajectoryPoint {
    JointTrajectoryPoint {
        positions: pos.to_vec(),
        velocities: vel.to_vec(),
        time_from_start: at(t),
        ..Default::default()
    }
}

fn traj(names: &[&str], points: Vec<JointTrajectoryPoint>) -> JointTrajectory {
    JointTrajectory {
        joint_names: names.iter().map(|s| (*s).to_owned()).collect(),
        points,
        ..Default::default()
    }
}

#[test]
fn a_feasible_trajectory_starts_at_the_setpoint_and_passes_its_points() {
    let t = traj(
        &["elbow", "wrist"],
        vec![
            point(1.0, &[0.5, 1.0], &[0.2, 0.5]),
            point(2.0, &[0.8, 1.5], &[0.0, 0.0]),
        ],
    );
    let plan = Plan::new(&t, &info(), &state(0.2, 0.1)).unwrap();
    assert_eq!(plan.joints(), &[1, 0]);
    assert_eq!(plan.duration_s(), 2.0);
    let mut s = SetpointSample::new(9, 1);
    plan.fill(0.0, &mut s);
    assert_eq!(
        (s.get(1).unwrap().position_rad, s.get(0).unwrap().position_rad),
        (0.1, 0.2)
    );
    plan.fill(1.0, &mut s);
    assert!((s.get(1).unwrap().position_rad - 0.5).abs() < 1e-12);
    assert!((s.get(0).unwrap().velocity_rad_s - 0.5).abs() < 1e-12);
    plan.fill(5.0, &mut s); // held at the end
    let end = s.get(0).unwrap();
    assert!(
        (end.position_rad - 1.5).abs() < 1e-12 && end.velocity_rad_s.abs() < 1e-12,
        "{end:?}"
    );
    assert!(s.get(2).is_none());
}

#[test]
fn each_limit_rejects_the_whole_trajectory_naming_joint_quantity_and_time() {
    let (info, st) = (info(), state(0.0, 0.0));
    // 2.5 rad in 1.25 s, rest to rest: cubic peak velocity 1.5 · 2 = 3 rad/s > 2 (9.6 rad/s² at the ends).
    let fast = traj(&["wrist"], vec![point(1.25, &[2.5], &[0.0])]);
    match Plan::new(&fast, &info, &st).unwrap_err() {
        Rejection::Limit {
            joint,
            quantity: Quantity::Velocity,
            t_s,
            value,
            limit,
        } => {
            assert_eq!((joint.as_str(), limit), ("wrist", 2.0));
            assert!(value > 2.0 && t_s > 0.0 && t_s < 1.25, "{value} at {t_s}");
        }
        other => panic!("{other}"),
    }
    // Points inside ±3 rad whose velocity carries the curve past 3 rad between them (3.12 rad at 2.27 s).
    let overshoot = traj(
        &["wrist"],
        vec![point(2.0, &[2.9], &[1.5]), point(2.8, &[2.9], &[0.0])],
    );
    assert!(matches!(
        Plan::new(&overshoot, &info, &st).unwrap_err(),
        Rejection::Limit {
            quantity: Quantity::Position,
            limit: 3.0,
            ..
        }
    ));
    // 0.5 rad in 0.5 s: peak velocity 1.5 rad/s is within 2, but the cubic's 12 rad/s² at the ends is not 10.
    let sharp = traj(&["wrist"], vec![point(0.5, &[0.5], &[0.0])]);
    assert!(matches!(
        Plan::new(&sharp, &info, &st).unwrap_err(),
        Rejection::Limit {
            quantity: Quantity::Acceleration,
            limit: 10.0,
            ..
        }
    ));
    // The same move over 1 s is fine (3 rad/s² at the ends, 0.75 rad/s at the middle).
    assert!(Plan::new(&traj(&["wrist"], vec![point(1.0, &[0.5], &[0.0])]), &info, &st).is_ok());
}

#[test]
fn malformed_messages_are_rejected_with_their_reason() {
    let (info, st) = (info(), state(0.0, 0.0));
    let ok = || point(1.0, &[0.1], &[0.0]);
    let cases: Vec<(JointTrajectory, &str)> = vec![
        (traj(&[], vec![ok()]), "no joint names"),
        (traj(&["wrist"], vec![]), "no points"),
        (traj(&["shoulder"], vec![ok()]), "'shoulder' is not one"),
        (
            traj(&["wrist", "wrist"], vec![point(1.0, &[0.1, 0.1], &[])]),
            "named twice",
        ),
        (
            traj(&["wrist"], vec![point(1.0, &[0.1, 0.2], &[0.0])]),
            "positions has 2 entries, expected 1",
        ),
        (
            traj(&["wrist"], vec![point(1.0, &[0.1], &[]), ok()]),
            "velocities must be given",
        ),
        (
            traj(&["wrist"], vec![point(1.0, &[f64::NAN], &[0.0])]),
            "positions[0] is not finite",
        ),
        (
            traj(&["wrist"], vec![ok(), point(1.0, &[0.2], &[0.0])]),
            "does not come after",
        ),
        (
            traj(&["wrist"], vec![point(0.0, &[0.5], &[0.0]), ok()]),
            "starts at 0.5 rad but its setpoint is 0",
        ),
        (traj(&["wrist"], vec![point(1.0, &[0.1], &[0.3])]), "ends moving"),
        (
            traj(&["wrist"], vec![point(4000.0, &[0.1], &[0.0])]),
            "lasts 4000 s",
        ),
        (
            traj(&["wrist"], vec![point(0.0, &[0.0], &[0.0])]),
            "no point after the start",
        ),
    ];
    for (t, want) in cases {
        let got = Plan::new(&t, &info, &st).unwrap_err().to_string();
        assert!(got.contains(want), "want '{want}', got '{got}'");
    }
    let mut late = traj(&["wrist"], vec![ok()]);
    late.header.stamp = Time { sec: 5, nanosec: 0 };
    assert!(matches!(
        Plan::new(&late, &info, &st),
        Err(Rejection::StartTime { sec: 5, .. })
    ));
    let mut acc_only = traj(&["wrist"], vec![point(1.0, &[0.1], &[])]);
    acc_only.points[0].accelerations = vec![0.0];
    assert!(matches!(
        Plan::new(&acc_only, &info, &st),
        Err(Rejection::Mixed {
            field: "accelerations",
            ..
        })
    ));
}

#[test]
fn accelerations_make_it_quintic() {
    let mut p1 = point(1.0, &[0.5], &[0.4]);
    p1.accelerations = vec![-1.0];
    let mut p2 = point(2.0, &[1.0], &[0.0]);
    p2.accelerations = vec![0.0];
    let plan = Plan::new(&traj(&["wrist"], vec![p1, p2]), &info(), &state(0.0, 0.0)).unwrap();
    let s = plan.sample(0, 1.0);
    assert!(
        (s.acc + 1.0).abs() < 1e-9,
        "the point's acceleration is met: {s:?}"
    );
    let mut sample = SetpointSample::new(1, 1);
    plan.fill(1.0, &mut sample);
    assert!((sample.get(0).unwrap().acceleration_rad_s2 + 1.0).abs() < 1e-9);
}

#[test]
fn positions_only_get_velocities_without_overshoot_at_a_turn() {
    // Up to 0.6, back to 0.2: the turning knot gets velocity 0, so the curve never passes 0.6.
    let t = traj(
        &["wrist"],
        vec![
            point(1.0, &[0.3], &[]),
            point(2.0, &[0.6], &[]),
            point(3.0, &[0.2], &[]),
        ],
    );
    let plan = Plan::new(&t, &info(), &state(0.0, 0.0)).unwrap();
    assert!(
        (plan.sample(0, 1.0).vel - 0.3).abs() < 1e-12,
        "mean of the chords 0.3 and 0.3"
    );
    assert_eq!(plan.sample(0, 2.0).vel, 0.0);
    let max = (0..=3000)
        .map(|k| plan.sample(0, f64::from(k) * 1e-3).pos)
        .fold(f64::MIN, f64::max);
    assert!(max <= 0.6 + 1e-12, "{max}");
    assert!(plan.sample(0, 3.0).vel.abs() < 1e-12);
}
