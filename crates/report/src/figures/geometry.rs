//! Polyline preparation for compact, correct SVG: clipping to the axes box and
//! simplification in pixel units.
//!
//! - [`clip`]: the parts of a sampled curve inside a box [x₀, x₁] × [y₀, y₁] (Liang–Barsky
//!   per segment, crossing points interpolated), so a curve that leaves the axes (an
//!   unstable run) is cut at the frame instead of being drawn over the labels. Non-finite
//!   samples break the curve.
//! - [`simplify`]: Ramer–Douglas–Peucker with the distance measured in pixels: points whose
//!   removal moves the drawn line by less than `tol_px` are dropped. At 0.25 px a 2 000-row
//!   trajectory typically keeps a few hundred points and looks identical.

/// A point in data coordinates.
pub type Pt = (f64, f64);

/// The parts of the polyline (xs[k], ys[k]) inside the box `bx` × `by`.
pub fn clip(xs: &[f64], ys: &[f64], bx: (f64, f64), by: (f64, f64)) -> Vec<Vec<Pt>> {
    let mut pieces: Vec<Vec<Pt>> = Vec::new();
    let mut cur: Vec<Pt> = Vec::new();
    // Whether the previous segment ended inside the box at its own end point.
    let mut open = false;
    let n = xs.len().min(ys.len());
    let finish = |cur: &mut Vec<Pt>, pieces: &mut Vec<Vec<Pt>>| {
        if cur.len() >= 2 {
            pieces.push(std::mem::take(cur));
        } else {
            cur.clear();
        }
    };
    for k in 0..n.saturating_sub(1) {
        let (p, q) = ((xs[k], ys[k]), (xs[k + 1], ys[k + 1]));
        if !(p.0.is_finite() && p.1.is_finite() && q.0.is_finite() && q.1.is_finite()) {
            finish(&mut cur, &mut pieces);
            open = false;
            continue;
        }
        match clip_segment(p, q, bx, by) {
            Some((a, b, t0, t1)) => {
                if !(open && t0 == 0.0) {
                    finish(&mut cur, &mut pieces);
                    cur.push(a);
                }
                cur.push(b);
                open = t1 == 1.0;
                if !open {
                    finish(&mut cur, &mut pieces);
                }
            }
            None => {
                finish(&mut cur, &mut pieces);
                open = false;
            }
        }
    }
    finish(&mut cur, &mut pieces);
    pieces
}

/// Liang–Barsky: the part of segment p→q inside the box, as points and parameters
/// (t = 0 returns p and t = 1 returns q exactly).
fn clip_segment(p: Pt, q: Pt, bx: (f64, f64), by: (f64, f64)) -> Option<(Pt, Pt, f64, f64)> {
    let (dx, dy) = (q.0 - p.0, q.1 - p.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (den, num) in [
        (-dx, p.0 - bx.0),
        (dx, bx.1 - p.0),
        (-dy, p.1 - by.0),
        (dy, by.1 - p.1),
    ] {
        if den == 0.0 {
            if num < 0.0 {
                return None;
            }
        } else {
            let t = num / den;
            if den < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    let at = |t: f64| {
        if t == 0.0 {
            p
        } else if t == 1.0 {
            q
        } else {
            (p.0 + t * dx, p.1 + t * dy)
        }
    };
    Some((at(t0), at(t1), t0, t1))
}

/// Ramer–Douglas–Peucker on `pts` with distances in pixels (`sx`, `sy` pixels per data
/// unit); the first and last points are kept.
pub fn simplify(pts: &[Pt], sx: f64, sy: f64, tol_px: f64) -> Vec<Pt> {
    let n = pts.len();
    if n <= 2 {
        return pts.to_vec();
    }
    let px: Vec<(f64, f64)> = pts.iter().map(|&(x, y)| (x * sx, y * sy)).collect();
    let mut keep = vec![false; n];
    keep[0] = true;
    keep[n - 1] = true;
    let mut stack = vec![(0usize, n - 1)];
    while let Some((i, j)) = stack.pop() {
        if j <= i + 1 {
            continue;
        }
        let (mut worst, mut at) = (0.0f64, i);
        for k in i + 1..j {
            let d = segment_distance(px[k], px[i], px[j]);
            if d > worst {
                worst = d;
                at = k;
            }
        }
        if worst > tol_px {
            keep[at] = true;
            stack.push((i, at));
            stack.push((at, j));
        }
    }
    pts.iter()
        .zip(&keep)
        .filter(|(_, k)| **k)
        .map(|(p, _)| *p)
        .collect()
}

/// Distance from point p to the segment a–b.
fn segment_distance(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p.0 - a.0 - t * dx).powi(2) + (p.1 - a.1 - t * dy).powi(2)).sqrt()
}

/// A padded axis range [lo, hi] covering `values` (non-finite ignored): 5 % of the span
/// on each side; a flat or empty set gets a span of ±max(|v|·5 %, `min_half_span`).
pub fn padded_range(values: impl Iterator<Item = f64>, min_half_span: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if lo > hi {
        return (-min_half_span, min_half_span);
    }
    let span = hi - lo;
    let half_min = (0.05 * lo.abs().max(hi.abs())).max(min_half_span);
    if span < 2.0 * half_min {
        let mid = 0.5 * (lo + hi);
        return (mid - half_min, mid + half_min);
    }
    (lo - 0.05 * span, hi + 0.05 * span)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clipping_cuts_at_the_frame_and_interpolates() {
        // y = x on [0, 4], box y ∈ [1, 3]: one piece from (1,1) to (3,3).
        let xs = [0.0, 2.0, 4.0];
        let ys = [0.0, 2.0, 4.0];
        let p = clip(&xs, &ys, (0.0, 4.0), (1.0, 3.0));
        assert_eq!(p, vec![vec![(1.0, 1.0), (2.0, 2.0), (3.0, 3.0)]]);
        // Out and back in: two pieces.
        let ys = [0.0, 5.0, 0.0];
        let xs = [0.0, 1.0, 2.0];
        let p = clip(&xs, &ys, (0.0, 2.0), (-1.0, 1.0));
        assert_eq!(p.len(), 2);
        assert_eq!(p[0], vec![(0.0, 0.0), (0.2, 1.0)]);
        assert_eq!(p[1], vec![(1.8, 1.0), (2.0, 0.0)]);
        // NaN breaks the line.
        let p = clip(
            &[0.0, 1.0, 2.0, 3.0, 4.0],
            &[0.0, 0.5, f64::NAN, 0.5, 0.0],
            (0.0, 4.0),
            (-1.0, 1.0),
        );
        assert_eq!(
            p,
            vec![vec![(0.0, 0.0), (1.0, 0.5)], vec![(3.0, 0.5), (4.0, 0.0)]]
        );
    }

    #[test]
    fn simplification_error_stays_below_tolerance() {
        // A sampled sine: every dropped sample lies within tol of the kept polyline.
        let xs: Vec<f64> = (0..2001).map(|k| k as f64 * 0.005).collect();
        let pts: Vec<Pt> = xs.iter().map(|&x| (x, (3.0 * x).sin())).collect();
        let (sx, sy, tol) = (100.0, 80.0, 0.25);
        let s = simplify(&pts, sx, sy, tol);
        assert!(s.len() < 250, "{} points kept", s.len());
        assert_eq!(s.first(), pts.first());
        assert_eq!(s.last(), pts.last());
        for &(x, y) in &pts {
            let d = s
                .windows(2)
                .map(|w| {
                    segment_distance(
                        (x * sx, y * sy),
                        (w[0].0 * sx, w[0].1 * sy),
                        (w[1].0 * sx, w[1].1 * sy),
                    )
                })
                .fold(f64::INFINITY, f64::min);
            assert!(d <= tol + 1e-9, "sample ({x}, {y}) is {d} px off");
        }
        // A vertical jump (two rows at one time) is kept.
        let jump = vec![(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (2.0, 1.0)];
        assert_eq!(simplify(&jump, 10.0, 10.0, 0.25), jump);
    }

    #[test]
    fn padded_ranges() {
        assert_eq!(padded_range([0.0, 10.0].into_iter(), 1e-3), (-0.5, 10.5));
        let (lo, hi) = padded_range([1.0, 1.0].into_iter(), 1e-3);
        assert!((lo - 0.95).abs() < 1e-12 && (hi - 1.05).abs() < 1e-12);
        assert_eq!(padded_range([0.0].into_iter(), 1e-3), (-1e-3, 1e-3));
        assert_eq!(padded_range(std::iter::empty(), 2.0), (-2.0, 2.0));
    }
}
