//! Tustin mapping of poles and zeros and their grouping into first/second-order sections (startup only).
//!
//! Each continuous root `r` maps to `z_r = (c + r)/(c − r)` with `c = 2/T` (or `ω₀/tan(ω₀T/2)` when
//! pre-warped); a zero at infinity maps to `z = −1`. What the sections store is not `z_r` but
//! `ε_r = 1 − z_r = −2r/(c − r)`, computed directly: for K_r's slow pole at 1 kHz `ε ≈ 9.93e-7`, which
//! `1 − z_r` would only give to ~8 digits.

use num_complex::Complex64;

/// One root after the Tustin map, as `ε = 1 − z`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Root {
    pub eps: Complex64,
}

impl Root {
    /// Tustin-maps a finite continuous root `r` (rad/s) with the bilinear constant `c` (1/s).
    pub fn from_continuous(r: Complex64, c: f64) -> Self {
        Self {
            eps: -2.0 * r / (c - r),
        }
    }

    /// A zero at `s = ∞`, which Tustin maps to `z = −1`.
    pub fn at_nyquist() -> Self {
        Self {
            eps: Complex64::new(2.0, 0.0),
        }
    }

    fn is_real(self) -> bool {
        self.eps.im == 0.0
    }
}

/// A group of one real root or two roots (a conjugate pair or two real roots), as the monic polynomial
/// `δ + c0` (order 1) or `δ² + c1 δ + c0` (order 2) in `δ = z − 1`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Factor {
    pub order: u8,
    pub c1: f64,
    pub c0: f64,
    /// The root nearest to `z = 1` (smallest |ε|), used to pair poles with zeros.
    pub key: Complex64,
}

impl Factor {
    fn single(r: Root) -> Self {
        Self {
            order: 1,
            c1: 0.0,
            c0: r.eps.re,
            key: r.eps,
        }
    }

    fn pair(a: Root, b: Root) -> Self {
        // (δ + εa)(δ + εb): for a conjugate pair the sum and product are real (2 Re ε, |ε|²).
        let (c1, c0) = if a.is_real() && b.is_real() {
            (a.eps.re + b.eps.re, a.eps.re * b.eps.re)
        } else {
            (2.0 * a.eps.re, a.eps.norm_sqr())
        };
        let key = if a.eps.norm() <= b.eps.norm() {
            a.eps
        } else {
            b.eps
        };
        Self {
            order: 2,
            c1,
            c0,
            key,
        }
    }
}

/// A section `N(δ)/D(δ)` with monic numerator and denominator of the same order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct SectionSpec {
    pub den: Factor,
    pub num: Factor,
}

/// Splits roots into conjugate pairs (one representative with `im > 0` each) and reals sorted nearest-to-1
/// first.
fn split(roots: &[Root]) -> (Vec<Root>, Vec<Root>) {
    let mut reals: Vec<Root> = roots.iter().copied().filter(|r| r.is_real()).collect();
    reals.sort_by(|a, b| a.eps.re.abs().total_cmp(&b.eps.re.abs()));
    let pairs = roots.iter().copied().filter(|r| r.eps.im > 0.0).collect();
    (pairs, reals)
}

fn conj(r: Root) -> Root {
    Root { eps: r.eps.conj() }
}

/// Groups `poles` and `zeros` (same count; complex ones as conjugate pairs) into sections, ordered so that
/// the section with the pole nearest to `z = 1` comes **last** (the anti-windup and `reset_to_output` act on
/// it).
///
/// Real poles get first-order sections with the nearest real zero where real zeros are available; the
/// remaining real roots are paired; every second-order pole group then takes the nearest remaining
/// second-order zero group.
///
/// Returns `None` if the counts do not match (the caller pads zeros at infinity, so they always do).
pub(super) fn sections(poles: &[Root], zeros: &[Root]) -> Option<Vec<SectionSpec>> {
    if poles.len() != zeros.len() {
        return None;
    }
    let (pole_pairs, mut pole_reals) = split(poles);
    let (zero_pairs, mut zero_reals) = split(zeros);
    let n_first = pole_reals.len().min(zero_reals.len());

    let mut out = Vec::new();
    // First-order sections: the slowest real poles, each with the nearest remaining real zero.
    let singles: Vec<Root> = pole_reals.drain(..n_first).collect();
    for p in singles {
        let z = take_nearest(&mut zero_reals, p.eps, |r| r.eps)?;
        out.push(SectionSpec {
            den: Factor::single(p),
            num: Factor::single(z),
        });
    }
    // Second-order groups: conjugate pairs plus the leftover reals (an even number) taken two by two.
    let mut den_groups: Vec<Factor> = pole_pairs.iter().map(|&p| Factor::pair(p, conj(p))).collect();
    den_groups.extend(pole_reals.chunks(2).filter_map(|c| match c {
        [a, b] => Some(Factor::pair(*a, *b)),
        _ => None,
    }));
    zero_reals.sort_by(|a, b| a.eps.re.abs().total_cmp(&b.eps.re.abs()));
    let mut num_groups: Vec<Factor> = zero_pairs.iter().map(|&z| Factor::pair(z, conj(z))).collect();
    num_groups.extend(zero_reals.chunks(2).filter_map(|c| match c {
        [a, b] => Some(Factor::pair(*a, *b)),
        _ => None,
    }));
    den_groups.sort_by(|a, b| a.key.norm().total_cmp(&b.key.norm()));
    for d in den_groups {
        let n = take_nearest(&mut num_groups, d.key, |f| f.key)?;
        out.push(SectionSpec { den: d, num: n });
    }
    // Fastest first, slowest (nearest z = 1) last.
    out.sort_by(|a, b| b.den.key.norm().total_cmp(&a.den.key.norm()));
    Some(out)
}

/// Removes and returns the item whose `key` is nearest to `eps`; `None` if `items` is empty.
fn take_nearest<T>(items: &mut Vec<T>, eps: Complex64, key: impl Fn(&T) -> Complex64) -> Option<T> {
    let idx = items
        .iter()
        .enumerate()
        .map(|(i, item)| (i, (key(item) - eps).norm()))
        .min_by(|a, b| a.1.total_cmp(&b.1))?
        .0;
    Some(items.swap_remove(idx))
}
