//! Number formatting and Markdown tables.
//!
//! Every number in a report goes through these functions, so equal data give byte-equal
//! text (the report is reproducible) and readers always see the same notation: plain
//! decimals for 10⁻⁴ ≤ |x| < 10⁶, else `1.2345e-7`.

use std::fmt::Write as _;

/// `x` with `digits` significant digits (≥ 1).
pub fn sig(x: f64, digits: usize) -> String {
    let digits = digits.max(1);
    if !x.is_finite() {
        return format!("{x}");
    }
    if x == 0.0 {
        return "0".into();
    }
    let a = x.abs();
    if !(1e-4..1e6).contains(&a) {
        let s = format!("{:.*e}", digits - 1, x);
        return tidy_exponent(&s);
    }
    let exp = a.log10().floor() as i32;
    let decimals = (digits as i32 - 1 - exp).max(0) as usize;
    let s = format!("{x:.decimals$}");
    // Rounding may carry into a new digit (9.9996 → 10.000): recount.
    let rounded: f64 = s.parse().unwrap_or(x);
    let exp2 = rounded.abs().log10().floor() as i32;
    let s = if exp2 > exp {
        let decimals = (digits as i32 - 1 - exp2).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        s
    };
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        return s[1..].to_string();
    }
    s
}

/// `x` with at most `digits` significant digits, trailing zeros removed (`10.0000` →
/// `10`, `0.100000` → `0.1`): for values a reader compares with the design file.
pub fn num(x: f64, digits: usize) -> String {
    let s = sig(x, digits);
    if s.contains('e') || !s.contains('.') {
        return s;
    }
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

/// `1.2300e-5` → `1.23e-5` (keeps at least one decimal digit out of the mantissa).
fn tidy_exponent(s: &str) -> String {
    match s.split_once('e') {
        Some((m, e)) if m.contains('.') => {
            let m = m.trim_end_matches('0').trim_end_matches('.');
            format!("{m}e{e}")
        }
        _ => s.to_string(),
    }
}

/// `x` with a fixed number of decimals (negative zero shown as 0).
pub fn fixed(x: f64, decimals: usize) -> String {
    let s = format!("{x:.decimals$}");
    if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
        s[1..].to_string()
    } else {
        s
    }
}

/// An optional number: `—` for None.
pub fn opt(x: Option<f64>, f: impl Fn(f64) -> String) -> String {
    x.map_or_else(|| "—".to_string(), f)
}

/// A complex number re ± j·im.
pub fn complex(re: f64, im: f64, digits: usize) -> String {
    if im == 0.0 {
        num(re, digits)
    } else if im > 0.0 {
        format!("{} + {}j", num(re, digits), num(im, digits))
    } else {
        format!("{} − {}j", num(re, digits), num(-im, digits))
    }
}

/// Column alignment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Align {
    Left,
    Right,
}

/// A Markdown table being built.
#[derive(Debug, Clone, Default)]
pub struct Table {
    header: Vec<(String, Align)>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// A table with these columns.
    pub fn new(header: &[(&str, Align)]) -> Self {
        Table {
            header: header.iter().map(|(h, a)| (h.to_string(), *a)).collect(),
            rows: Vec::new(),
        }
    }

    /// Append a row (as many cells as columns; `|` in a cell is escaped).
    pub fn row(&mut self, cells: Vec<String>) {
        debug_assert_eq!(cells.len(), self.header.len(), "table row length");
        self.rows.push(cells);
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// Whether there is no row.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The table as GitHub-flavoured Markdown.
    pub fn markdown(&self) -> String {
        let esc = |s: &str| s.replace('|', "\\|");
        let mut out = String::new();
        let _ = writeln!(
            out,
            "| {} |",
            self.header
                .iter()
                .map(|(h, _)| esc(h))
                .collect::<Vec<_>>()
                .join(" | ")
        );
        let _ = writeln!(
            out,
            "|{}",
            self.header
                .iter()
                .map(|(_, a)| match a {
                    Align::Left => ":---|",
                    Align::Right => "---:|",
                })
                .collect::<String>()
        );
        for r in &self.rows {
            let _ = writeln!(
                out,
                "| {} |",
                r.iter().map(|c| esc(c)).collect::<Vec<_>>().join(" | ")
            );
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn significant_digits() {
        assert_eq!(sig(1.23456, 4), "1.235");
        assert_eq!(sig(-0.0123456, 3), "-0.0123");
        assert_eq!(sig(123456.0, 3), "123456");
        assert_eq!(sig(9.9996, 4), "10.00");
        assert_eq!(sig(1.5e-7, 3), "1.5e-7");
        assert_eq!(sig(-2.0e9, 4), "-2e9");
        assert_eq!(sig(0.0, 4), "0");
        assert_eq!(sig(-1e-12 * 0.0, 4), "0");
        assert_eq!(fixed(-0.0001, 2), "0.00");
        assert_eq!(complex(-1.0, -2.5, 3), "-1 − 2.5j");
        assert_eq!(num(10.0, 6), "10");
        assert_eq!(num(0.1, 6), "0.1");
        assert_eq!(num(123456.0, 3), "123456");
        assert_eq!(num(1.5e-7, 3), "1.5e-7");
    }

    #[test]
    fn markdown_table_escapes_pipes() {
        let mut t = Table::new(&[("a", Align::Left), ("|b|", Align::Right)]);
        t.row(vec!["x".into(), "1|2".into()]);
        assert_eq!(
            t.markdown(),
            "| a | \\|b\\| |\n|:---|---:|\n| x | 1\\|2 |\n"
        );
    }
}
