//! The paper's experiment (a 3π/2 rad move) on the engine with the simulated wrist joint: the nominal plant
//! and 20 seeded random plants (±20 % on J, k_t, k_b, as `JointParams::sample(seed, 0, 0.2)`), each with
//! K_d = 0 and with the rated-depth oil loss, at 1 kHz. Deterministic: ManualClock, no noise.
//!
//! - `cargo run --release -p rtd --example plant_sweep`: K_r (+ feedforward) alone, one table per oil case.
//! - `... -- --observer 300`: K_r alone and K_r + the disturbance observer at 300 rad/s side by side on the
//!   same plants, then a step load torque during hold (peak error, recovery) with and without it.
//! - `... -- --observer 300 --summary`: only the counts (for scanning bandwidths).
//! - `... -- --scan 200,300,600`: one row per observer bandwidth (counts, worst overshoot/settling/|i_q| and
//!   the i_q noise at hold), K_r alone first, for the bandwidth tables of `docs/robustness.md`.
//! - `--jerk J` (any mode): jerk-limited moves with jerk bound J rad/s³ instead of the trapezoid.
//! - `--noise-lsb N` (any mode): white Gaussian noise of N LSB rms (16 bit, one motor turn = 65536 LSB) on
//!   the simulated resolver's angle, before its quantization. Seeded per plant: still deterministic.
//! - `--current-delay-ms D` (any mode): the board's current loop as a pure delay of D ms instead (the paper's
//!   own model of it is a 5 ms delay).
//! - `--model-kd-scale S` (any mode): the nominal model (feedforward and observer) assumes S times the oil
//!   loss K_d the simulated joint has (default 1; 0 = the model omits the oil loss, as at an unknown depth).
//! - `--period-ms P` (any mode): the loop period (default 1 ms).
//! - `--current-tau-ms T` (any mode): the simulated board's current loop as a first-order lag of T ms
//!   (default 1.25 ms, i.e. the paper's ~5 ms settling).
//! - `--plants N` (any mode): N random plants (seeds 0..N) instead of 20; with `--observer` the summary gives the
//!   fraction of random plants that meet the figure with its exact (Clopper–Pearson) binomial 95 % interval.
//! - `--controller N/D` (any mode): that controller instead of K_r (e.g. `joint-design synthesize`'s).
//! - `--help`: this list.

use core::time::Duration;

use rtd::engine::JointSettings;
use rtd::engine::settings::{ObserverSettings, ProfileShape};
use rtd::rig::{self as experiment, MoveMetrics, OilCase, Rig};
use rtd_ipc_types::{Command, FaultBits};
use rtd_joint_sim::SimJointConfig;
use rtd_model::current_loop::CurrentLoopModel;
use rtd_model::resolver::RAD_PER_COUNT;
use rtd_model::{DisturbanceTorques, JointParams};

const RUN: Duration = Duration::from_secs(15);
/// Random plants per case unless `--plants` says otherwise.
const PLANTS: u64 = 20;
/// The load steps of the hold test, N·m on the motor shaft (0.1 N·m is `engine_faults.rs`'s dragging load).
const LOADS_NM: [f64; 2] = [0.01, 0.1];

#[derive(Clone, Debug)]
struct Options {
    observer_rad_s: Option<f64>,
    scan: Vec<f64>,
    jerk_rad_s3: Option<f64>,
    noise_lsb: f64,
    current_tau_ms: Option<f64>,
    current_delay_ms: Option<f64>,
    period: Duration,
    model_kd_scale: f64,
    summary: bool,
    plants: u64,
    controller: Option<rtd_control::TransferFunction>,
}

const HELP: &str =
    "plant_sweep: the paper's 3π/2 move on the nominal and N random plants (docs/robustness.md)

  (no option)            K_r alone, one table per oil case
  --observer W           K_r alone and K_r + the observer at W rad/s side by side, then a step load at hold
  --summary              with --observer: only the counts
  --scan W1,W2,..        one row per observer bandwidth, K_r alone first
  --plants N             N random plants (seeds 0..N, default 20)
  --jerk J               jerk-limited moves, J rad/s³
  --noise-lsb N          resolver noise, N LSB rms
  --current-delay-ms D   the board's current loop as a pure delay of D ms
  --current-tau-ms T     the board's current loop as a first-order lag of T ms (default 1.25)
  --model-kd-scale S     the nominal model assumes S × the plant's oil loss (default 1)
  --period-ms P          loop period (default 1)
  --controller N/D       the controller instead of K_r: comma-separated coefficients, descending powers
                         (as joint-design synthesize prints K(s), e.g. 1,2/1,3,4 for (s+2)/(s^2+3s+4))";

fn options() -> Result<Options, String> {
    let mut o = Options {
        observer_rad_s: None,
        scan: Vec::new(),
        jerk_rad_s3: None,
        noise_lsb: 0.0,
        current_tau_ms: None,
        current_delay_ms: None,
        period: Duration::from_millis(1),
        model_kd_scale: 1.0,
        summary: false,
        plants: PLANTS,
        controller: None,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut number = |what: &str| -> Result<f64, String> {
            args.next()
                .and_then(|v| v.parse().ok())
                .ok_or_else(|| format!("{what} needs a number"))
        };
        match a.as_str() {
            "--observer" => o.observer_rad_s = Some(number("--observer")?),
            "--jerk" => o.jerk_rad_s3 = Some(number("--jerk")?),
            "--current-delay-ms" => o.current_delay_ms = Some(number("--current-delay-ms")?),
            "--model-kd-scale" => o.model_kd_scale = number("--model-kd-scale")?,
            "--period-ms" => o.period = Duration::from_secs_f64(number("--period-ms")? * 1e-3),
            "--noise-lsb" => o.noise_lsb = number("--noise-lsb")?,
            "--current-tau-ms" => o.current_tau_ms = Some(number("--current-tau-ms")?),
            "--scan" => {
                o.scan = args
                    .next()
                    .ok_or("--scan needs a list")?
                    .split(',')
                    .map(|v| v.trim().parse::<f64>().map_err(|e| format!("--scan {v}: {e}")))
                    .collect::<Result<_, _>>()?;
            }
            "--summary" => o.summary = true,
            "--controller" => {
                let v = args.next().ok_or("--controller needs N/D")?;
                let coeffs = |part: &str| -> Result<Vec<f64>, String> {
                    part.split(',')
                        .map(|c| {
                            c.trim()
                                .parse::<f64>()
                                .map_err(|e| format!("--controller {c}: {e}"))
                        })
                        .collect()
                };
                let (n, d) = v.split_once('/').ok_or("--controller needs N/D")?;
                o.controller = Some(
                    rtd_control::TransferFunction::new(&coeffs(n)?, &coeffs(d)?)
                        .map_err(|e| format!("--controller: {e}"))?,
                );
            }
            "--plants" => {
                o.plants = args
                    .next()
                    .and_then(|v| v.parse().ok())
                    .filter(|&n| n > 0)
                    .ok_or("--plants needs a whole number ≥ 1")?;
            }
            "--help" | "-h" => {
                println!("{HELP}");
                std::process::exit(0);
            }
            other => return Err(format!("unknown argument {other} (--help lists the options)")),
        }
    }
    Ok(o)
}

/// The `--sim` wrist for `oil`, with the observer at `observer` rad/s (None = off) and the profile of `o`.
fn settings(oil: OilCase, observer: Option<f64>, o: &Options) -> JointSettings {
    let mut s = experiment::wrist_settings(oil);
    if let Some(k) = &o.controller {
        s.controller = k.clone();
    }
    s.model.oil_damping_nms_per_rad *= o.model_kd_scale;
    s.observer = observer.map_or_else(ObserverSettings::off, |bandwidth_rad_s| ObserverSettings {
        enabled: true,
        bandwidth_rad_s,
    });
    if let Some(jerk_rad_s3) = o.jerk_rad_s3 {
        s.profile = ProfileShape::JerkLimited { jerk_rad_s3 };
    }
    s
}

/// The simulated joint for `oil` and `plant` with the sensor noise and current loop of `o`.
fn sim(oil: OilCase, plant: Option<u64>, o: &Options) -> SimJointConfig {
    let mut sim = experiment::wrist_sim(oil, plant);
    sim.resolver.angle_noise_rad = o.noise_lsb * RAD_PER_COUNT;
    if let Some(tau_ms) = o.current_tau_ms {
        sim.current_loop.model = CurrentLoopModel::FirstOrderLag {
            time_constant_s: tau_ms * 1e-3,
        };
    }
    if let Some(delay_ms) = o.current_delay_ms {
        sim.current_loop.model = CurrentLoopModel::Delay {
            delay_s: delay_ms * 1e-3,
        };
    }
    sim
}

fn meets(m: &MoveMetrics, limit_a: f64) -> bool {
    m.faults.is_empty()
        && m.overshoot_pct <= 0.5
        && m.settling_time_s.is_some_and(|t| t <= 0.76)
        && m.max_abs_iq_a <= limit_a
}

fn settle(m: &MoveMetrics) -> String {
    m.settling_time_s
        .map_or_else(|| "> 15".to_owned(), |t| format!("{t:.3}"))
}

fn ratios(p: &JointParams) -> String {
    let n = JointParams::paper_nominal();
    format!(
        "{:.3} | {:.3} | {:.3}",
        p.inertia_kgm2 / n.inertia_kgm2,
        p.torque_constant_nm_per_a / n.torque_constant_nm_per_a,
        p.viscous_damping_nms_per_rad / n.viscous_damping_nms_per_rad
    )
}

/// The nominal plant (None), then the random plants 0..`o.plants`.
fn plants(o: &Options) -> impl Iterator<Item = Option<u64>> + use<> {
    std::iter::once(None).chain((0..o.plants).map(Some))
}

fn label(plant: Option<u64>) -> String {
    plant.map_or_else(|| "nominal".to_owned(), |p| format!("{p}"))
}

/// The original table: K_r alone.
fn kr_table(oil: OilCase, o: &Options) -> Result<(), Box<dyn std::error::Error>> {
    let limit = JointSettings::paper_wrist("w").limits.current_a;
    println!(
        "| plant | J/J₀ | k_t/k_t₀ | k_b/k_b₀ | overshoot % | settling ±0.5 % (s) | max abs(i_q) (A) | max following error (rad) | faults | meets 0.5 % / 0.76 s |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut met = 0;
    let mut settled = Vec::new();
    for plant in plants(o) {
        let sim = sim(oil, plant, o);
        let params = sim.effective_params();
        let m = experiment::paper_move(settings(oil, None, o), sim, o.period, RUN)?;
        println!(
            "| {} | {} | {:.2} | {} | {:.2} | {:.3} | {} | {} |",
            label(plant),
            ratios(&params),
            m.overshoot_pct,
            settle(&m),
            m.max_abs_iq_a,
            m.max_following_error_rad,
            m.faults,
            if meets(&m, limit) { "yes" } else { "no" },
        );
        if plant.is_some() {
            met += usize::from(meets(&m, limit));
            settled.push(m.settling_time_s.unwrap_or(f64::INFINITY));
        }
    }
    settled.sort_by(f64::total_cmp);
    let median = settled.get(settled.len() / 2).copied().unwrap_or(f64::NAN);
    let worst = settled.last().copied().unwrap_or(f64::NAN);
    println!(
        "\n{met} of {} random plants meet the paper's figure; settling time median {median:.2} s, worst {worst:.2} s.\n",
        o.plants
    );
    Ok(())
}

/// K_r alone and K_r + observer side by side; returns (runs meeting with the observer, runs).
fn compare_table(oil: OilCase, bw: f64, o: &Options) -> Result<(usize, usize), Box<dyn std::error::Error>> {
    let limit = JointSettings::paper_wrist("w").limits.current_a;
    if !o.summary {
        println!(
            "| plant | J/J₀ | k_t/k_t₀ | k_b/k_b₀ | K_r: overshoot % | K_r: settling (s) | K_r: max abs(i_q) (A) | K_r meets | +DOB: overshoot % | +DOB: settling (s) | +DOB: max abs(i_q) (A) | +DOB: max following error (rad) | +DOB: i_q rms at hold (mA) | +DOB: faults | +DOB meets |"
        );
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    }
    let (mut met_kr, mut met_dob, mut runs) = (0, 0, 0);
    // The same counts over the random plants only (the nominal plant is not a draw).
    let (mut random_kr, mut random_dob) = (0, 0);
    let (mut worst_os, mut worst_ts, mut worst_iq) = (0.0_f64, 0.0_f64, 0.0_f64);
    for plant in plants(o) {
        let sim = sim(oil, plant, o);
        let params = sim.effective_params();
        let kr = experiment::paper_move(settings(oil, None, o), sim.clone(), o.period, RUN)?;
        let dob = experiment::paper_move(settings(oil, Some(bw), o), sim, o.period, RUN)?;
        runs += 1;
        met_kr += usize::from(meets(&kr, limit));
        met_dob += usize::from(meets(&dob, limit));
        if plant.is_some() {
            random_kr += u64::from(meets(&kr, limit));
            random_dob += u64::from(meets(&dob, limit));
        }
        worst_os = worst_os.max(dob.overshoot_pct);
        worst_ts = worst_ts.max(dob.settling_time_s.unwrap_or(f64::INFINITY));
        worst_iq = worst_iq.max(dob.max_abs_iq_a);
        if !o.summary {
            println!(
                "| {} | {} | {:.2} | {} | {:.2} | {} | {:.3} | {} | {:.2} | {:.3} | {:.1} | {} | {} |",
                label(plant),
                ratios(&params),
                kr.overshoot_pct,
                settle(&kr),
                kr.max_abs_iq_a,
                if meets(&kr, limit) { "yes" } else { "no" },
                dob.overshoot_pct,
                settle(&dob),
                dob.max_abs_iq_a,
                dob.max_following_error_rad,
                1e3 * dob.hold_iq_rms_a,
                dob.faults,
                if meets(&dob, limit) { "yes" } else { "no" },
            );
        }
    }
    println!(
        "\n{oil:?}, observer {bw} rad/s: K_r alone meets 0.5 % / 0.76 s on {met_kr} of {runs} runs, K_r + observer on \
         {met_dob} of {runs}; with the observer worst overshoot {worst_os:.3} %, worst settling {worst_ts:.3} s, \
         max abs(i_q) {worst_iq:.2} A.\n"
    );
    println!(
        "{oil:?}, random plants only: K_r alone {}; K_r + observer at {bw} rad/s {}.\n",
        fraction(random_kr, o.plants),
        fraction(random_dob, o.plants)
    );
    Ok((met_dob, runs))
}

/// `k of n = p % (95 % CI lo–hi %)`, the interval exact (Clopper–Pearson).
fn fraction(k: u64, n: u64) -> String {
    let (lo, hi) = clopper_pearson(k, n);
    format!(
        "{k} of {n} = {:.1} % (95 % CI {:.1}–{:.1} %)",
        100.0 * k as f64 / n as f64,
        100.0 * lo,
        100.0 * hi
    )
}

/// P(X ≥ k) for X ~ Binomial(n, p), summed in log space (exact enough for n up to ~10⁶).
fn binomial_upper_tail(k: u64, n: u64, p: f64) -> f64 {
    if k == 0 {
        return 1.0;
    }
    if p <= 0.0 {
        return 0.0;
    }
    if p >= 1.0 {
        return 1.0;
    }
    let ln_choose = |i: u64| -> f64 { (1..=i).map(|j| ((n - i + j) as f64 / j as f64).ln()).sum() };
    let (lp, lq) = (p.ln(), (1.0 - p).ln());
    let mut ln_c = ln_choose(k);
    let mut sum = 0.0;
    for i in k..=n {
        sum += (ln_c + i as f64 * lp + (n - i) as f64 * lq).exp();
        ln_c += ((n - i) as f64 / (i + 1) as f64).ln();
    }
    sum.min(1.0)
}

/// The exact two-sided 95 % interval for a binomial proportion k/n: the p where P(X ≥ k) = 2.5 % (lower) and
/// P(X ≤ k) = 2.5 % (upper), found by bisection.
fn clopper_pearson(k: u64, n: u64) -> (f64, f64) {
    let solve = |f: &dyn Fn(f64) -> f64| {
        // f increases with p from ≤ 0 at 0 to ≥ 0 at 1.
        let (mut a, mut b) = (0.0_f64, 1.0_f64);
        for _ in 0..60 {
            let m = 0.5 * (a + b);
            if f(m) < 0.0 { a = m } else { b = m }
        }
        0.5 * (a + b)
    };
    let lo = if k == 0 {
        0.0
    } else {
        solve(&|p| binomial_upper_tail(k, n, p) - 0.025)
    };
    // P(X ≤ k) = 1 − P(X ≥ k + 1) falls with p.
    let hi = if k == n {
        1.0
    } else {
        solve(&|p| 0.025 - (1.0 - binomial_upper_tail(k + 1, n, p)))
    };
    (lo, hi)
}

/// Worst figures of one controller over the 21 runs of one oil case.
#[derive(Clone, Copy, Debug, Default)]
struct Worst {
    met: usize,
    overshoot_pct: f64,
    settling_s: f64,
    max_abs_iq_a: f64,
    hold_iq_rms_a: f64,
}

impl Worst {
    fn add(&mut self, m: &MoveMetrics, limit_a: f64) {
        self.met += usize::from(meets(m, limit_a));
        self.overshoot_pct = self.overshoot_pct.max(m.overshoot_pct);
        self.settling_s = self.settling_s.max(m.settling_time_s.unwrap_or(f64::INFINITY));
        self.max_abs_iq_a = self.max_abs_iq_a.max(m.max_abs_iq_a);
        self.hold_iq_rms_a = self.hold_iq_rms_a.max(m.hold_iq_rms_a);
    }
}

/// One row per bandwidth (K_r alone first): the 42 runs' counts and worst figures.
fn scan_table(o: &Options) -> Result<(), Box<dyn std::error::Error>> {
    let limit = JointSettings::paper_wrist("w").limits.current_a;
    println!(
        "| ω_o (rad/s) | dry | oil | all | worst overshoot dry / oil (%) | worst settling dry / oil (s) | max abs(i_q) dry / oil (A) | worst i_q rms at hold dry / oil (mA) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let rows = std::iter::once(None).chain(o.scan.iter().copied().map(Some));
    for bw in rows {
        let mut w = [Worst::default(); 2];
        let mut runs = 0;
        for (slot, oil) in w.iter_mut().zip([OilCase::Dry, OilCase::RatedDepth]) {
            for plant in plants(o) {
                let m = experiment::paper_move(settings(oil, bw, o), sim(oil, plant, o), o.period, RUN)?;
                slot.add(&m, limit);
                runs += 1;
            }
        }
        let [d, r] = w;
        let per_case = o.plants + 1;
        println!(
            "| {} | {}/{per_case} | {}/{per_case} | {}/{runs} | {:.3} / {:.3} | {} / {} | {:.2} / {:.2} | {:.1} / {:.1} |",
            bw.map_or_else(|| "K_r alone".to_owned(), |b| format!("{b}")),
            d.met,
            r.met,
            d.met + r.met,
            d.overshoot_pct,
            r.overshoot_pct,
            secs(d.settling_s),
            secs(r.settling_s),
            d.max_abs_iq_a,
            r.max_abs_iq_a,
            1e3 * d.hold_iq_rms_a,
            1e3 * r.hold_iq_rms_a,
        );
    }
    println!();
    Ok(())
}

fn secs(t: f64) -> String {
    if t.is_finite() {
        format!("{t:.3}")
    } else {
        "> 15".to_owned()
    }
}

/// What a step load during hold did.
struct LoadResponse {
    peak_error_rad: f64,
    /// From the step until |error| stays below 1 mrad; None if not within the record (or faulted).
    recovery_s: Option<f64>,
    max_abs_iq_a: f64,
    faults: FaultBits,
}

/// Hold the nominal joint at 0 for 0.5 s, then a step load `load_nm` on the motor shaft; 5 s record.
fn hold_against_load(
    oil: OilCase,
    observer: Option<f64>,
    load_nm: f64,
    o: &Options,
) -> Result<LoadResponse, Box<dyn std::error::Error>> {
    let mut rig = Rig::single(settings(oil, observer, o), sim(oil, None, o), o.period)?;
    rig.run(5);
    rig.command(0, Command::Enable)
        .map_err(experiment::RigError::Rejected)?;
    rig.command(0, Command::SetZero { position_rad: 0.0 })
        .map_err(experiment::RigError::Rejected)?;
    let per_s = 1.0 / o.period.as_secs_f64();
    rig.run((0.5 * per_s).round() as usize);
    if let Some(sim) = rig.sim(0)
        && let Some(joint) = sim.joints_mut().first_mut()
    {
        joint.set_disturbance(DisturbanceTorques {
            load_nm,
            ..DisturbanceTorques::default()
        });
    }
    let mut r = LoadResponse {
        peak_error_rad: 0.0,
        recovery_s: None,
        max_abs_iq_a: 0.0,
        faults: FaultBits::empty(),
    };
    let mut last_out = 0.0;
    let cycles = (5.0 * per_s).round() as u32;
    for k in 0..cycles {
        rig.step();
        let s = rig.state(0);
        let e = s.position_rad;
        r.peak_error_rad = r.peak_error_rad.max(e.abs());
        r.max_abs_iq_a = r.max_abs_iq_a.max(s.iq_command_a.abs());
        r.faults.insert(s.faults);
        if e.abs() > 1e-3 {
            last_out = f64::from(k + 1) * o.period.as_secs_f64();
        }
    }
    if r.faults.is_empty() && last_out < f64::from(cycles) * o.period.as_secs_f64() {
        r.recovery_s = Some(last_out);
    }
    Ok(r)
}

fn load_table(bw: f64, o: &Options) -> Result<(), Box<dyn std::error::Error>> {
    println!(
        "| oil | load (N·m, motor shaft) | K_r: peak error (rad) | K_r: recovery to 1 mrad (s) | K_r: faults | +DOB: peak error (rad) | +DOB: recovery to 1 mrad (s) | +DOB: max abs(i_q) (A) | +DOB: faults |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for oil in [OilCase::Dry, OilCase::RatedDepth] {
        for load in LOADS_NM {
            let kr = hold_against_load(oil, None, load, o)?;
            let dob = hold_against_load(oil, Some(bw), load, o)?;
            let rec = |r: &LoadResponse| {
                r.recovery_s
                    .map_or_else(|| "> 5".to_owned(), |t| format!("{t:.3}"))
            };
            println!(
                "| {oil:?} | {load} | {:.4} | {} | {} | {:.4} | {} | {:.2} | {} |",
                kr.peak_error_rad,
                rec(&kr),
                kr.faults,
                dob.peak_error_rad,
                rec(&dob),
                dob.max_abs_iq_a,
                dob.faults,
            );
        }
    }
    println!();
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let o = options()?;
    println!(
        "Conditions: period {} ms, resolver noise {} LSB rms (16 bit), current loop {}, model K_d = {} × the \
         plant's{}.\n",
        o.period.as_secs_f64() * 1e3,
        o.noise_lsb,
        o.current_delay_ms.map_or_else(
            || format!("τ = {} ms", o.current_tau_ms.unwrap_or(1.25)),
            |d| format!("delay {d} ms")
        ),
        o.model_kd_scale,
        o.jerk_rad_s3
            .map_or_else(String::new, |j| format!(", jerk-limited {j} rad/s³"))
    );
    if !o.scan.is_empty() {
        return scan_table(&o);
    }
    match o.observer_rad_s {
        None => {
            for oil in [OilCase::Dry, OilCase::RatedDepth] {
                let kd = oil.oil_damping(JointParams::paper_nominal().gear_ratio);
                println!("### K_d = {kd:.4} N·m·s/rad ({oil:?})\n");
                kr_table(oil, &o)?;
            }
        }
        Some(bw) => {
            let (mut met, mut runs) = (0, 0);
            for oil in [OilCase::Dry, OilCase::RatedDepth] {
                if !o.summary {
                    let kd = oil.oil_damping(JointParams::paper_nominal().gear_ratio);
                    println!("### K_d = {kd:.4} N·m·s/rad ({oil:?}), observer {bw} rad/s\n");
                }
                let (m, r) = compare_table(oil, bw, &o)?;
                met += m;
                runs += r;
            }
            println!("All: K_r + observer at {bw} rad/s meets the figure on {met} of {runs} runs.\n");
            if !o.summary {
                println!("### Step load during hold (nominal plant, at 0 rad), observer {bw} rad/s\n");
                load_table(bw, &o)?;
            }
        }
    }
    Ok(())
}
