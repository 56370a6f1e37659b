//! Plain-text tables for the human-readable output (aligned columns, a rule under the header).

/// Renders `rows` under `headers`, each column padded to its widest cell.
pub fn render(headers: &[&str], rows: &[Vec<String>]) -> String {
    let cols = headers.len();
    let mut widths: Vec<usize> = headers.iter().map(|h| h.chars().count()).collect();
    for row in rows {
        for (w, cell) in widths.iter_mut().zip(row.iter()) {
            *w = (*w).max(cell.chars().count());
        }
    }
    let line = |cells: &mut dyn Iterator<Item = &str>| {
        let mut s = String::new();
        for (i, (cell, w)) in cells.zip(widths.iter()).enumerate() {
            if i > 0 {
                s.push_str("  ");
            }
            s.push_str(cell);
            if i + 1 < cols {
                s.extend(std::iter::repeat_n(' ', w - cell.chars().count()));
            }
        }
        s.truncate(s.trim_end().len());
        s.push('\n');
        s
    };
    let mut out = line(&mut headers.iter().copied());
    let total: usize = widths.iter().sum::<usize>() + 2 * cols.saturating_sub(1);
    out.extend(std::iter::repeat_n('-', total));
    out.push('\n');
    for row in rows {
        out.push_str(&line(&mut row.iter().map(String::as_str)));
    }
    out
}

/// Formats a value with `sig` significant digits, scientific outside [1e-3, 1e6).
pub fn num(v: f64, sig: usize) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e6).contains(&a) {
        return format!("{:.*e}", sig.saturating_sub(1), v);
    }
    let digits = if a == 0.0 { 0 } else { a.log10().floor() as i64 };
    let decimals = (sig as i64 - 1 - digits).max(0) as usize;
    format!("{v:.decimals$}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_align() {
        let t = render(&["a", "long"], &[vec!["xyz".into(), "1".into()]]);
        assert_eq!(t, "a    long\n---------\nxyz  1\n");
    }

    #[test]
    fn numbers_keep_significant_digits() {
        assert_eq!(num(19717.9, 4), "19718");
        assert_eq!(num(0.07901, 3), "0.0790");
        assert_eq!(num(2.414e-8, 3), "2.41e-8");
        assert_eq!(num(0.0, 3), "0.00");
    }
}
