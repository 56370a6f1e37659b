use super::*;
use proptest::prelude::*;

/// Either profile behind one interface for the shared property checks.
#[derive(Clone, Copy, Debug)]
enum Any {
    Trap(TrapezoidProfile),
    Jerk(JerkLimitedProfile),
}

impl Any {
    fn sample(&self, t: f64) -> Sample {
        match self {
            Self::Trap(p) => p.sample(t),
            Self::Jerk(p) => p.sample(t),
        }
    }
    fn duration(&self) -> f64 {
        match self {
            Self::Trap(p) => p.duration(),
            Self::Jerk(p) => p.duration(),
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Limits {
    v: f64,
    a: f64,
    j: Option<f64>,
}

/// Checks the invariants of the module docs on a dense grid; `v_start` is the start velocity, `end` the
/// expected end state (position, velocity).
fn check(p: Any, lim: Limits, p0: f64, v0: f64, end: (f64, f64)) -> Result<(), TestCaseError> {
    let dur = p.duration();
    prop_assert!(dur.is_finite() && dur >= 0.0);
    let scale = 1.0 + p0.abs() + end.0.abs() + v0.abs() * dur;
    let tol = 1e-9 * scale;
    let v_bound = lim.v.max(v0.abs()).max(end.1.abs()) * (1.0 + 1e-9) + 1e-12;
    let s0 = p.sample(0.0);
    prop_assert_eq!(s0.pos, p0);
    prop_assert_eq!(s0.vel, v0);
    let n = 3000;
    let h = dur / f64::from(n);
    let mut prev = s0;
    for i in 1..=n + 1 {
        let t = f64::from(i) * h;
        let s = p.sample(t);
        prop_assert!(
            s.acc.abs() <= lim.a * (1.0 + 1e-9),
            "|a| = {} > {} at t = {t}",
            s.acc,
            lim.a
        );
        prop_assert!(s.vel.abs() <= v_bound, "|v| = {} > {v_bound} at t = {t}", s.vel);
        // Continuity and consistency: p' = v, v' = a with |a| ≤ a_max (and |a'| ≤ j_max).
        let dp = s.pos - prev.pos - 0.5 * (s.vel + prev.vel) * h;
        let jerk_term = lim.j.map_or(lim.a, |j| j * h) * h * h;
        prop_assert!(dp.abs() <= jerk_term + tol, "position jump {dp} at t = {t}");
        prop_assert!(
            (s.vel - prev.vel).abs() <= lim.a * h * (1.0 + 1e-9) + tol,
            "velocity jump at t = {t}"
        );
        if let Some(j) = lim.j {
            prop_assert!(
                (s.acc - prev.acc).abs() <= j * h * (1.0 + 1e-9) + 1e-9 * lim.a,
                "acc jump at t = {t}"
            );
        }
        prev = s;
    }
    // Exactly at the end state from the duration on, and the segments arrive there (no jump at the end).
    let e = p.sample(dur);
    prop_assert_eq!(e.pos, end.0);
    prop_assert_eq!(e.vel, end.1);
    prop_assert_eq!(e.acc, 0.0);
    let just_before = p.sample(dur * (1.0 - 1e-12));
    prop_assert!(
        (just_before.pos - end.0).abs() <= tol,
        "end mismatch {}",
        just_before.pos - end.0
    );
    prop_assert!((just_before.vel - end.1).abs() <= 2e-12 * dur * lim.a + 1e-9 * (1.0 + lim.v + v0.abs()));
    Ok(())
}

fn limits_strategy() -> impl Strategy<Value = (f64, f64, f64)> {
    (0.05..20.0_f64, 0.05..200.0_f64, 0.5..5000.0_f64)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn trapezoid_plan_respects_limits_and_ends_at_target(
        p0 in -10.0..10.0_f64,
        target in -10.0..10.0_f64,
        v0_rel in -2.0..2.0_f64,
        (v, a, _) in limits_strategy(),
    ) {
        let v0 = v0_rel * v;
        let p = TrapezoidProfile::plan(p0, v0, target, v, a).unwrap();
        check(Any::Trap(p), Limits { v, a, j: None }, p0, v0, (target, 0.0))?;
    }

    #[test]
    fn jerk_limited_plan_respects_limits_and_ends_at_target(
        p0 in -10.0..10.0_f64,
        target in -10.0..10.0_f64,
        v0_rel in -2.0..2.0_f64,
        (v, a, j) in limits_strategy(),
    ) {
        let v0 = v0_rel * v;
        let p = JerkLimitedProfile::plan(p0, v0, target, v, a, j).unwrap();
        check(Any::Jerk(p), Limits { v, a, j: Some(j) }, p0, v0, (target, 0.0))?;
    }

    #[test]
    fn stops_and_ramps_respect_limits(
        p0 in -10.0..10.0_f64, v0 in -20.0..20.0_f64, vt in -20.0..20.0_f64, (_, a, j) in limits_strategy()
    ) {
        let lim = Limits { v: v0.abs().max(vt.abs()), a, j: None };
        let s = TrapezoidProfile::stop(p0, v0, a).unwrap();
        prop_assert_eq!(s.target(), p0 + v0 * v0.abs() / (2.0 * a));
        check(Any::Trap(s), lim, p0, v0, (s.target(), 0.0))?;
        let r = TrapezoidProfile::velocity_ramp(p0, v0, vt, a).unwrap();
        check(Any::Trap(r), lim, p0, v0, (r.target(), vt))?;
        let lim_j = Limits { j: Some(j), ..lim };
        let s = JerkLimitedProfile::stop(p0, v0, a, j).unwrap();
        check(Any::Jerk(s), lim_j, p0, v0, (s.target(), 0.0))?;
        let r = JerkLimitedProfile::velocity_ramp(p0, v0, vt, a, j).unwrap();
        check(Any::Jerk(r), lim_j, p0, v0, (r.target(), vt))?;
        // After the ramp the velocity is held.
        let later = r.sample(r.duration() + 2.0);
        prop_assert_eq!(later.vel, vt);
        prop_assert!((later.pos - (r.target() + 2.0 * vt)).abs() < 1e-12 * (1.0 + later.pos.abs()));
    }

    /// The S-curve never takes less time than the trapezoid with the same v and a limits, and approaches it
    /// as the jerk limit grows.
    #[test]
    fn jerk_limited_is_no_faster_than_trapezoid(
        p0 in -10.0..10.0_f64, target in -10.0..10.0_f64, (v, a, j) in limits_strategy()
    ) {
        let t = TrapezoidProfile::plan(p0, 0.0, target, v, a).unwrap().duration();
        let s = JerkLimitedProfile::plan(p0, 0.0, target, v, a, j).unwrap().duration();
        prop_assert!(s >= t * (1.0 - 1e-12), "S-curve {s} < trapezoid {t}");
        let fast = JerkLimitedProfile::plan(p0, 0.0, target, v, a, j * 1e6).unwrap().duration();
        prop_assert!((fast - t).abs() <= 1e-2 * t + 1e-6, "j → ∞: {fast} vs {t}");
    }
}

#[test]
fn trapezoid_durations_match_closed_form() {
    // Long move: accelerate 2 s, cruise, brake 2 s: T = d/v + v/a.
    let p = TrapezoidProfile::plan(0.0, 0.0, 10.0, 2.0, 1.0).unwrap();
    assert!((p.duration() - 7.0).abs() < 1e-12);
    assert_eq!(
        p.sample(1.0),
        Sample {
            pos: 0.5,
            vel: 1.0,
            acc: 1.0
        }
    );
    assert!((p.sample(3.5).vel - 2.0).abs() < 1e-15 && p.sample(3.5).acc == 0.0);
    // Short move (triangle): T = 2 sqrt(d/a).
    let p = TrapezoidProfile::plan(1.0, 0.0, 0.0, 10.0, 4.0).unwrap();
    assert!((p.duration() - 1.0).abs() < 1e-12);
    assert!((p.sample(0.5).vel + 2.0).abs() < 1e-12);
    // The paper's experiment with the sim config's limits (3π/2 rad, 12 rad/s, 60 rad/s²): reaches 12 rad/s,
    // T = d/v + v/a = 0.593 s.
    let d = 1.5 * core::f64::consts::PI;
    let p = TrapezoidProfile::plan(0.0, 0.0, d, 12.0, 60.0).unwrap();
    assert!((p.duration() - (d / 12.0 + 12.0 / 60.0)).abs() < 1e-12);
}

#[test]
fn jerk_limited_durations_match_closed_form() {
    // Reaches a_max and v_max: T = d/v + v/a + a/j.
    let p = JerkLimitedProfile::plan(0.0, 0.0, 10.0, 2.0, 1.0, 4.0).unwrap();
    assert!(
        (p.duration() - (5.0 + 2.0 + 0.25)).abs() < 1e-12,
        "{}",
        p.duration()
    );
    // Peak acceleration is reached and held, peak velocity is v_max.
    assert!((p.sample(1.0).acc - 1.0).abs() < 1e-12);
    assert!((p.sample(3.6).vel - 2.0).abs() < 1e-12);
    // Very short move: neither a_max nor v_max reached; d = 2 j (T/4)³ ⇒ T = 4 (d/(2j))^(1/3).
    let p = JerkLimitedProfile::plan(0.0, 0.0, 1e-3, 2.0, 1.0, 4.0).unwrap();
    let want = 4.0 * (1e-3_f64 / 8.0).cbrt();
    assert!((p.duration() - want).abs() < 1e-9, "{} vs {want}", p.duration());
}

#[test]
fn degenerate_and_reversing_moves() {
    // Already there, at rest.
    let p = TrapezoidProfile::plan(1.0, 0.0, 1.0, 1.0, 1.0).unwrap();
    assert_eq!(p.duration(), 0.0);
    assert_eq!(
        p.sample(5.0),
        Sample {
            pos: 1.0,
            vel: 0.0,
            acc: 0.0
        }
    );
    let p = JerkLimitedProfile::plan(1.0, 0.0, 1.0, 1.0, 1.0, 1.0).unwrap();
    assert_eq!(p.duration(), 0.0);
    // At the target but moving: must overshoot and come back.
    let p = TrapezoidProfile::plan(0.0, 1.0, 0.0, 2.0, 1.0).unwrap();
    let peak = (0..1000)
        .map(|i| p.sample(f64::from(i) * p.duration() / 1000.0).pos)
        .fold(f64::MIN, f64::max);
    assert!(
        (peak - 0.5).abs() < 1e-3,
        "turns at the braking distance, got {peak}"
    );
    assert_eq!(p.sample(p.duration()).pos, 0.0);
    // Moving away from the target: turn around first.
    let p = JerkLimitedProfile::plan(0.0, -1.0, 5.0, 2.0, 1.0, 10.0).unwrap();
    assert!(p.sample(0.5).pos < 0.0);
    assert_eq!(p.sample(p.duration()).pos, 5.0);
    // Faster than v_max (limit lowered mid-move): brake down to v_max, never speed up.
    let p = TrapezoidProfile::plan(0.0, 5.0, 100.0, 2.0, 1.0).unwrap();
    assert!(p.sample(1.0).vel < 5.0 && (p.sample(10.0).vel - 2.0).abs() < 1e-12);
}

#[test]
fn rejects_bad_inputs() {
    assert_eq!(
        TrapezoidProfile::plan(0.0, 0.0, 1.0, 0.0, 1.0),
        Err(ProfileError::InvalidLimit {
            name: "v_max",
            value: 0.0
        })
    );
    assert!(matches!(
        JerkLimitedProfile::plan(0.0, 0.0, 1.0, 1.0, 1.0, f64::NAN),
        Err(ProfileError::InvalidLimit { name: "j_max", .. })
    ));
    assert!(matches!(
        TrapezoidProfile::plan(0.0, f64::INFINITY, 1.0, 1.0, 1.0),
        Err(ProfileError::NonFinite { name: "v0", .. })
    ));
    assert!(matches!(
        TrapezoidProfile::stop(f64::NAN, 0.0, 1.0),
        Err(ProfileError::NonFinite { name: "p0", .. })
    ));
    // NaN time samples the start.
    let p = TrapezoidProfile::plan(0.0, 0.0, 1.0, 1.0, 1.0).unwrap();
    assert_eq!(p.sample(f64::NAN), Sample::default());
}
