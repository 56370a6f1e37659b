//! Tiny fixed-size dense helpers for the exact discretization in [`crate::joint`] (no allocation).
//!
//! Only what the model needs: the matrix exponential of a small square matrix by scaling and squaring
//! with a Taylor series. Not a general linear-algebra library.

/// Square matrix, row-major.
pub(crate) type Mat<const N: usize> = [[f64; N]; N];

fn identity<const N: usize>() -> Mat<N> {
    let mut m = [[0.0; N]; N];
    for (i, row) in m.iter_mut().enumerate() {
        if let Some(x) = row.get_mut(i) {
            *x = 1.0;
        }
    }
    m
}

fn transpose<const N: usize>(a: &Mat<N>) -> Mat<N> {
    let mut t = [[0.0; N]; N];
    for (i, row) in a.iter().enumerate() {
        for (j, &x) in row.iter().enumerate() {
            if let Some(y) = t.get_mut(j).and_then(|r| r.get_mut(i)) {
                *y = x;
            }
        }
    }
    t
}

fn dot<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

pub(crate) fn mul<const N: usize>(a: &Mat<N>, b: &Mat<N>) -> Mat<N> {
    let bt = transpose(b);
    let mut c = [[0.0; N]; N];
    for (crow, arow) in c.iter_mut().zip(a) {
        for (cij, bcol) in crow.iter_mut().zip(&bt) {
            *cij = dot(arow, bcol);
        }
    }
    c
}

pub(crate) fn mul_vec<const N: usize>(a: &Mat<N>, x: &[f64; N]) -> [f64; N] {
    let mut y = [0.0; N];
    for (yi, row) in y.iter_mut().zip(a) {
        *yi = dot(row, x);
    }
    y
}

/// Max-row-sum norm.
fn norm_inf<const N: usize>(a: &Mat<N>) -> f64 {
    a.iter()
        .map(|r| r.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// `e^A` by scaling (‖A/2^s‖ ≤ 1/2) and squaring with an 18-term Taylor series: truncation error below
/// 1e-22 relative before squaring. Non-finite input gives non-finite output.
pub(crate) fn expm<const N: usize>(a: &Mat<N>) -> Mat<N> {
    let norm = norm_inf(a);
    let mut squarings = 0u32;
    let mut scale = 1.0;
    while norm * scale > 0.5 && squarings < 64 {
        scale *= 0.5;
        squarings += 1;
    }
    let mut scaled = *a;
    for row in &mut scaled {
        for x in row.iter_mut() {
            *x *= scale;
        }
    }
    // Horner: I + A(I + A/2(I + A/3(...)))
    let mut e = identity::<N>();
    for k in (1..=18u32).rev() {
        let mut t = mul(&scaled, &e);
        let inv_k = 1.0 / f64::from(k);
        for (trow, irow) in t.iter_mut().zip(identity::<N>()) {
            for (x, i) in trow.iter_mut().zip(irow) {
                *x = *x * inv_k + i;
            }
        }
        e = t;
    }
    for _ in 0..squarings {
        e = mul(&e, &e);
    }
    e
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn expm_of_a_diagonal_and_a_nilpotent_matrix() {
        let d = [[-3.0, 0.0], [0.0, 2.0]];
        let e = expm(&d);
        assert!((e[0][0] - (-3.0f64).exp()).abs() < 1e-15);
        assert!((e[1][1] / 2.0f64.exp() - 1.0).abs() < 1e-14);
        assert_eq!(e[0][1], 0.0);
        // [[0, t], [0, 0]] -> [[1, t], [0, 1]]
        let n = [[0.0, 5.0], [0.0, 0.0]];
        let e = expm(&n);
        assert!((e[0][1] - 5.0).abs() < 1e-13 && (e[0][0] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn expm_of_a_rotation() {
        let w = 7.3;
        let e = expm(&[[0.0, w], [-w, 0.0]]);
        assert!((e[0][0] - w.cos()).abs() < 1e-13);
        assert!((e[0][1] - w.sin()).abs() < 1e-13);
    }
}
