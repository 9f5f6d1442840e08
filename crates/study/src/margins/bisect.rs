//! The critical clearing time of one fault: the longest fault duration after which the
//! system stays stable, found on a stability map d ↦ stable(d) by a coarse scan that
//! brackets it, then bisection of the bracket.
//!
//! The scan evaluates the map at `scan_points` durations evenly spaced on
//! [d_min, d_max] (they are independent, so a caller may evaluate them in parallel).
//! Its outcome:
//! - every point stable: [`CctOutcome::StableUpTo`] (no CCT below d_max);
//! - every point unstable: [`CctOutcome::UnstableFrom`] (no CCT above d_min);
//! - a stable point after an unstable one: [`CctOutcome::NonMonotone`], with the points,
//!   instead of a bracket that would be wrong;
//! - else the last stable and the first unstable point bracket the CCT, and bisection
//!   halves the bracket until it is at most `tol` wide ([`CctOutcome::Found`]).
//!
//! Inside the bracket the map is taken to be monotone: a stable window narrower than the
//! scan's spacing is not seen (more scan points find it).

/// The finest final bracket a search may ask for [s].
pub const MIN_TOL_S: f64 = 1e-6;

/// The search settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BisectSettings {
    /// Shortest and longest fault duration searched [s], 0 < d_min < d_max.
    pub d_min: f64,
    pub d_max: f64,
    /// Width of the final bracket [s].
    pub tol: f64,
    /// Durations of the coarse scan (≥ 2, d_min and d_max included).
    pub scan_points: usize,
}

impl Default for BisectSettings {
    fn default() -> Self {
        BisectSettings {
            d_min: 0.01,
            d_max: 1.0,
            tol: 1e-3,
            scan_points: 8,
        }
    }
}

impl BisectSettings {
    /// Check the settings; the message names the offending setting.
    pub fn validate(&self) -> Result<(), String> {
        let v = excite_sim::error::readable_value;
        if !(self.d_min.is_finite() && self.d_min > 0.0) {
            return Err(format!(
                "--d-min {}: the shortest fault duration searched must be > 0 s",
                v(self.d_min)
            ));
        }
        if self.d_min < MIN_TOL_S {
            return Err(format!(
                "--d-min {}: the shortest fault duration searched must be ≥ 1e-6 s (the \
                 resolution of the located event times)",
                v(self.d_min)
            ));
        }
        if !(self.d_max.is_finite() && self.d_max > self.d_min) {
            return Err(format!(
                "--d-max {}: the longest fault duration searched must exceed --d-min, {} s",
                v(self.d_max),
                v(self.d_min)
            ));
        }
        // Below 1 µs a bracket is finer than the event times the integrator locates
        // (and, at 1e-17, than the spacing of f64 near 1 s: the bisection would not end).
        if !(self.tol.is_finite() && self.tol >= MIN_TOL_S && self.tol < self.d_max - self.d_min) {
            return Err(format!(
                "--tol {}: must be ≥ 1e-6 s (the resolution of the located event times) \
                 and below the searched span {} s",
                excite_sim::error::readable_value(self.tol),
                self.d_max - self.d_min
            ));
        }
        if self.scan_points < 2 {
            return Err(format!(
                "scan points {}: at least 2 (both ends of [--d-min, --d-max])",
                self.scan_points
            ));
        }
        Ok(())
    }

    /// The scan's durations, ascending.
    pub fn scan(&self) -> Vec<f64> {
        let n = self.scan_points;
        (0..n)
            .map(|k| self.d_min + (self.d_max - self.d_min) * k as f64 / (n - 1) as f64)
            .collect()
    }
}

/// The result of a CCT search. Durations in s; `runs` counts the evaluations of the map.
#[derive(Debug, Clone, PartialEq)]
pub enum CctOutcome {
    /// Stable at `stable_s`, unstable at `unstable_s`, `unstable_s − stable_s ≤ tol`;
    /// the CCT is reported as the midpoint.
    Found {
        stable_s: f64,
        unstable_s: f64,
        runs: usize,
    },
    /// Stable at every scanned duration up to d_max.
    StableUpTo { d_max: f64, runs: usize },
    /// Unstable at every scanned duration down to d_min.
    UnstableFrom { d_min: f64, runs: usize },
    /// Stable at `stable_s` although unstable at the shorter `unstable_s`.
    NonMonotone {
        unstable_s: f64,
        stable_s: f64,
        runs: usize,
    },
}

impl CctOutcome {
    /// The critical clearing time [s] (the bracket's midpoint), if found.
    pub fn cct_s(&self) -> Option<f64> {
        match *self {
            CctOutcome::Found {
                stable_s,
                unstable_s,
                ..
            } => Some(0.5 * (stable_s + unstable_s)),
            _ => None,
        }
    }

    /// Evaluations of the stability map.
    pub fn runs(&self) -> usize {
        match *self {
            CctOutcome::Found { runs, .. }
            | CctOutcome::StableUpTo { runs, .. }
            | CctOutcome::UnstableFrom { runs, .. }
            | CctOutcome::NonMonotone { runs, .. } => runs,
        }
    }
}

/// Search the CCT of the stability map: `scan` evaluates the scan's durations (all at
/// once: the caller may run them in parallel) and `stable` one duration at a time.
pub fn critical_clearing_time<E>(
    settings: &BisectSettings,
    scan: impl FnOnce(&[f64]) -> Result<Vec<bool>, E>,
    mut stable: impl FnMut(f64) -> Result<bool, E>,
) -> Result<CctOutcome, E> {
    let points = settings.scan();
    let verdicts = scan(&points)?;
    assert_eq!(verdicts.len(), points.len(), "one verdict per scan point");
    let mut runs = points.len();
    let Some(first_unstable) = verdicts.iter().position(|s| !s) else {
        return Ok(CctOutcome::StableUpTo {
            d_max: settings.d_max,
            runs,
        });
    };
    if let Some(k) = verdicts[first_unstable..].iter().position(|s| *s) {
        return Ok(CctOutcome::NonMonotone {
            unstable_s: points[first_unstable],
            stable_s: points[first_unstable + k],
            runs,
        });
    }
    if first_unstable == 0 {
        return Ok(CctOutcome::UnstableFrom {
            d_min: settings.d_min,
            runs,
        });
    }
    let (mut lo, mut hi) = (points[first_unstable - 1], points[first_unstable]);
    while hi - lo > settings.tol {
        let mid = 0.5 * (lo + hi);
        runs += 1;
        if stable(mid)? {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Ok(CctOutcome::Found {
        stable_s: lo,
        unstable_s: hi,
        runs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(map: impl Fn(f64) -> bool + Copy, s: &BisectSettings) -> CctOutcome {
        critical_clearing_time::<()>(
            s,
            |d| Ok(d.iter().map(|&d| map(d)).collect()),
            |d| Ok(map(d)),
        )
        .unwrap()
    }

    #[test]
    fn monotone_map_gives_its_boundary_within_tol() {
        let s = BisectSettings::default();
        for boundary in [0.0123, 0.2, 0.4567, 0.999] {
            let out = run(|d| d < boundary, &s);
            let CctOutcome::Found {
                stable_s,
                unstable_s,
                runs,
            } = out
            else {
                panic!("{boundary}: {out:?}");
            };
            assert!(stable_s < boundary && boundary <= unstable_s, "{out:?}");
            assert!(unstable_s - stable_s <= s.tol);
            assert!((out.cct_s().unwrap() - boundary).abs() <= 0.5 * s.tol);
            // The scan brackets to 1/7 s; bisection to 1 ms takes ⌈log2(142)⌉ = 8 more.
            assert_eq!(runs, 8 + 8, "{out:?}");
        }
    }

    #[test]
    fn stable_or_unstable_everywhere_is_said() {
        let s = BisectSettings::default();
        assert_eq!(
            run(|_| true, &s),
            CctOutcome::StableUpTo {
                d_max: 1.0,
                runs: 8
            }
        );
        assert_eq!(
            run(|_| false, &s),
            CctOutcome::UnstableFrom {
                d_min: 0.01,
                runs: 8
            }
        );
    }

    #[test]
    fn a_stable_window_after_instability_is_reported_not_bracketed() {
        // Unstable on [0.3, 0.5), stable again on [0.5, 0.8): the scan points
        // 0.01, 0.151, 0.293, 0.434, 0.576, 0.717, 0.859, 1.0 see s s s u s s u u.
        let s = BisectSettings::default();
        let out = run(|d| !(0.3..0.5).contains(&d) && d < 0.8, &s);
        let CctOutcome::NonMonotone {
            unstable_s,
            stable_s,
            ..
        } = out
        else {
            panic!("{out:?}");
        };
        assert!((unstable_s - 0.434).abs() < 1e-3 && (stable_s - 0.576).abs() < 1e-3);
        assert!(out.cct_s().is_none());
    }

    #[test]
    fn settings_are_checked() {
        let ok = BisectSettings::default();
        assert!(ok.validate().is_ok());
        for bad in [
            BisectSettings { d_min: 0.0, ..ok },
            BisectSettings { d_max: 0.005, ..ok },
            BisectSettings { tol: 0.0, ..ok },
            BisectSettings { tol: 2.0, ..ok },
            BisectSettings {
                scan_points: 1,
                ..ok
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }
}
