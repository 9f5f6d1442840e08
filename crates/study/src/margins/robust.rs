//! Robustness: Monte Carlo over machine parameters and loading. Each sample perturbs
//! the design's data (every machine's parameter, every load, independently, uniformly
//! within ±the given fraction), solves the power flow again, initialises again, and
//! measures the CCT of the fault for every controller variant.
//!
//! Sample k draws from a ChaCha8 stream seeded with `seed` and positioned at stream k,
//! so a sample does not depend on which other samples are drawn or in which order
//! (deterministic, shardable). A sample's data go through the checks of the tables they
//! perturb — the machine table's own rules ([`excite_sim::MachineTable::validate`]: e.g.
//! x'_d ≤ x_d, x_q ≥ x'_d for a two-axis machine, KA and TA within their ranges) — and
//! through the power flow. A sample refused there is skipped, not redrawn nor clipped:
//! the samples kept are the stated uniform draw conditioned on valid data, and how many
//! were refused, and why, is counted per cause ([`RobustResult::skip_reasons`]) and
//! shown. A perturbation that changes nothing (a half-width of 0, `KA` with no
//! first-order exciter under the machine model, `xd` on classical machines …) is
//! refused before any sample.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

use super::{CctResult, CctSpec};
use crate::{Error, Study, Variant};
use excite_sim::device::DeviceData;
use excite_sim::{MachineData, MachineKind};

/// A perturbed quantity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Param {
    /// Inertia constant H of every machine.
    H,
    /// Transient reactance x'd.
    XdP,
    /// Synchronous reactance xd.
    Xd,
    /// Synchronous reactance xq.
    Xq,
    /// T'do.
    TdoP,
    /// Exciter gain KA.
    Ka,
    /// Exciter time constant TA.
    Ta,
    /// Active and reactive load of every load bus (one factor per bus, P and Q alike).
    Load,
}

impl Param {
    const ALL: [(Param, &'static str); 8] = [
        (Param::H, "H"),
        (Param::XdP, "xd_p"),
        (Param::Xd, "xd"),
        (Param::Xq, "xq"),
        (Param::TdoP, "Tdo_p"),
        (Param::Ka, "KA"),
        (Param::Ta, "TA"),
        (Param::Load, "load"),
    ];

    /// The key of the `--perturb` list.
    pub fn key(self) -> &'static str {
        Self::ALL
            .iter()
            .find(|(p, _)| *p == self)
            .map(|(_, k)| *k)
            .expect("every parameter has a key")
    }
}

/// `--perturb 'H=±20%,xd_p=±20%,load=±10%'`: relative half-widths per quantity.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Perturbation {
    pub items: Vec<(Param, f64)>,
}

impl std::str::FromStr for Perturbation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let mut items = Vec::new();
        for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let bad = || {
                format!(
                    "`{part}`: expected KEY=±P% with KEY one of {}",
                    Param::ALL.map(|(_, k)| k).join(", ")
                )
            };
            let (key, width) = part.split_once('=').ok_or_else(bad)?;
            let p = Param::ALL
                .iter()
                .find(|(_, k)| *k == key.trim())
                .map(|(p, _)| *p)
                .ok_or_else(bad)?;
            let w = width.trim();
            let w = w
                .strip_prefix('±')
                .or_else(|| w.strip_prefix("+-"))
                .unwrap_or(w);
            let (w, percent) = match w.strip_suffix('%') {
                Some(w) => (w, true),
                None => (w, false),
            };
            let mut x: f64 = w.trim().parse().map_err(|_| bad())?;
            if percent {
                x /= 100.0;
            }
            if !(x.is_finite() && (0.0..1.0).contains(&x)) {
                return Err(format!("`{part}`: the half-width must lie in [0, 100) %"));
            }
            if items.iter().any(|(q, _)| *q == p) {
                return Err(format!("`{key}` is perturbed twice"));
            }
            items.push((p, x));
        }
        if items.is_empty() {
            return Err("--perturb: no quantity given".into());
        }
        Ok(Perturbation { items })
    }
}

/// Why a sample was refused: a short cause (the key of [`RobustResult::skip_reasons`])
/// and the full message.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    pub cause: String,
    pub message: String,
}

/// The perturbed study of sample `k` (see the module documentation); its data refused
/// by the machine table's rules or by the power flow is a [`Refusal`].
pub fn perturbed_study(
    study: &Study,
    p: &Perturbation,
    seed: u64,
    k: u64,
) -> Result<Study, Refusal> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(k);
    let mut factor = |w: f64| 1.0 + w * (2.0 * rng.random::<f64>() - 1.0);
    let mut network = study.system.network.clone();
    let mut table = study.system.machines.clone();
    for &(param, w) in &p.items {
        match param {
            Param::Load => {
                for b in &mut network.buses {
                    let f = factor(w);
                    b.pd *= f;
                    b.qd *= f;
                }
            }
            _ => {
                for m in &mut table.machines {
                    let f = factor(w);
                    match param {
                        Param::H => m.h *= f,
                        Param::XdP => m.x_d_prime *= f,
                        Param::Xd => m.x_d *= f,
                        Param::Xq => m.x_q *= f,
                        Param::TdoP => m.t_do_prime *= f,
                        Param::Ka | Param::Ta => {
                            // The first-order Type-II exciter's constants (a TYPE2 device).
                            if let Some(p) = m.devices.iter_mut().find_map(DeviceData::type2_mut) {
                                match param {
                                    Param::Ka => p.k_a *= f,
                                    _ => p.t_a *= f,
                                }
                            }
                        }
                        Param::Load => unreachable!("handled above"),
                    }
                }
            }
        }
    }
    if let Err(e) = table.validate() {
        let cause = match &e {
            excite_sim::SimError::DeviceParameter { parameter, .. } => {
                format!("machine table rule on `{parameter}`")
            }
            _ => "machine table".into(),
        };
        return Err(Refusal {
            cause,
            message: format!("sample {k}: {e}"),
        });
    }
    let system = excite_sim::PowerSystem::new(
        network,
        table,
        study.file.spec.system.slack_bus,
        study.system.options,
    )
    .and_then(|s| s.with_network_model(study.system.network_model.clone()))
    .map_err(|e| Refusal {
        cause: "power flow or initial state".into(),
        message: format!("sample {k}: {e}"),
    })?;
    Ok(study.with_system(system))
}

/// Whether `param` enters the equations of machine `m` under the model `kind`.
fn acts_on(param: Param, kind: MachineKind, m: &MachineData) -> bool {
    match param {
        Param::H | Param::XdP => true,
        Param::Xd | Param::TdoP => kind != MachineKind::Classical,
        // x_q places the q axis of a two-axis machine only (T'_qo > 0).
        Param::Xq => kind == MachineKind::TwoAxis && m.t_qo_prime > 0.0,
        Param::Ka | Param::Ta => {
            kind != MachineKind::Classical && m.devices.iter().any(|d| d.type2().is_some())
        }
        Param::Load => false,
    }
}

/// Refuse a perturbation item that changes nothing of `study`.
pub fn check_effect(study: &Study, p: &Perturbation) -> Result<(), Error> {
    let kind = study.system.options.kind;
    for &(param, w) in &p.items {
        let item = format!("--perturb {}=±{}%", param.key(), w * 100.0);
        let why = if w == 0.0 {
            Some("a half-width of 0".to_string())
        } else if param == Param::Load {
            (!study
                .system
                .network
                .buses
                .iter()
                .any(|b| b.pd != 0.0 || b.qd != 0.0))
            .then(|| "the network has no load".to_string())
        } else if !study
            .system
            .machines
            .machines
            .iter()
            .any(|m| acts_on(param, kind, m))
        {
            Some(match param {
                Param::Ka | Param::Ta => format!(
                    "no machine has a first-order (type2/FO1) exciter under the {} model \
                     (classical machines have no exciter; the DC1A exciters of a controls \
                     table are not perturbed)",
                    kind.as_str()
                ),
                Param::Xq => format!(
                    "no machine is two-axis (T'_qo > 0) under the {} model: x_q is not used",
                    kind.as_str()
                ),
                _ => format!(
                    "the {} model does not use {} (classical machines: H, D, x'_d only)",
                    kind.as_str(),
                    param.key()
                ),
            })
        } else {
            None
        };
        if let Some(why) = why {
            return Err(Error::Input(format!(
                "{item}: changes nothing — {why}; the samples would all be the design"
            )));
        }
    }
    Ok(())
}

/// The robustness of one controller variant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustResult {
    pub fault: String,
    pub controller: String,
    pub samples: usize,
    /// Samples whose perturbed data or runs were refused, with the first reason.
    pub skipped: usize,
    pub first_skip_reason: Option<String>,
    /// The skipped samples by cause (a rule of the machine table with its column, the
    /// power flow, the CCT search); the counts add up to `skipped`.
    pub skip_reasons: std::collections::BTreeMap<String, usize>,
    /// Clearing time [s] the stability share is judged at, and the share of the valid
    /// samples stable there (CCT above it, or stable up to the longest duration).
    pub stable_at_s: f64,
    pub stable_share: f64,
    /// Samples with a non-monotone stability map (no CCT).
    pub non_monotone: usize,
    /// CCT distribution over the samples that have one [s]: median, 5 % and 95 %
    /// (nearest rank), and every CCT in sample order.
    pub cct_median_s: Option<f64>,
    pub cct_p5_s: Option<f64>,
    pub cct_p95_s: Option<f64>,
    pub cct_s: Vec<Option<f64>>,
    pub criterion: String,
    pub limit_deg: f64,
    pub horizon_s: f64,
    pub perturbation: Perturbation,
    pub seed: u64,
}

/// Nearest-rank quantile q ∈ (0, 1] of sorted values.
fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    let n = sorted.len();
    (n > 0).then(|| sorted[((q * n as f64).ceil() as usize).clamp(1, n) - 1])
}

/// Monte Carlo of `samples` perturbed studies × `variants` (samples on all cores).
pub fn robustness(
    study: &Study,
    spec: &CctSpec,
    variants: &[Variant],
    p: &Perturbation,
    samples: usize,
    seed: u64,
    stable_at_s: f64,
) -> Result<Vec<RobustResult>, Error> {
    robustness_observed(
        study,
        spec,
        variants,
        p,
        samples,
        seed,
        stable_at_s,
        &|_, _| {},
    )
}

/// [`robustness`], calling `on_sample(done, samples)` as each sample finishes (from the
/// worker threads): the progress of a long Monte Carlo.
#[allow(clippy::too_many_arguments)]
pub fn robustness_observed(
    study: &Study,
    spec: &CctSpec,
    variants: &[Variant],
    p: &Perturbation,
    samples: usize,
    seed: u64,
    stable_at_s: f64,
    on_sample: &(dyn Fn(usize, usize) + Sync),
) -> Result<Vec<RobustResult>, Error> {
    for v in variants {
        study.check_search(spec, v)?;
    }
    if samples == 0 {
        return Err(Error::Input("--samples: at least 1".into()));
    }
    let (d_min, d_max) = (spec.search.d_min, spec.search.d_max);
    if !(stable_at_s.is_finite() && stable_at_s >= d_min && stable_at_s <= d_max) {
        return Err(Error::Input(format!(
            "--stable-at {}: must be a clearing time within the searched durations \
             [{d_min}, {d_max}] s (--d-min, --d-max)",
            excite_sim::error::readable_value(stable_at_s)
        )));
    }
    check_effect(study, p)?;
    // Per sample: one result (or the refusal) per variant.
    let done = std::sync::atomic::AtomicUsize::new(0);
    let per_sample: Vec<Vec<Result<CctResult, Refusal>>> = (0..samples as u64)
        .into_par_iter()
        .map(|k| {
            let r = match perturbed_study(study, p, seed, k) {
                Ok(s) => variants
                    .iter()
                    .map(|v| {
                        s.cct(spec, v, false).map_err(|e| Refusal {
                            cause: "the CCT search".into(),
                            message: format!("sample {k}: {e}"),
                        })
                    })
                    .collect(),
                Err(e) => vec![Err(e); variants.len()],
            };
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            on_sample(n, samples);
            r
        })
        .collect();
    let mut out = Vec::with_capacity(variants.len());
    for (j, v) in variants.iter().enumerate() {
        let cells: Vec<&Result<CctResult, Refusal>> = per_sample.iter().map(|s| &s[j]).collect();
        let skipped = cells.iter().filter(|c| c.is_err()).count();
        let first_skip_reason = cells
            .iter()
            .find_map(|c| c.as_ref().err().map(|r| r.message.clone()));
        let mut skip_reasons = std::collections::BTreeMap::new();
        for r in cells.iter().filter_map(|c| c.as_ref().err()) {
            *skip_reasons.entry(r.cause.clone()).or_insert(0) += 1;
        }
        let ok: Vec<&CctResult> = cells.iter().filter_map(|c| c.as_ref().ok()).collect();
        let stable = ok
            .iter()
            .filter(|r| match r.outcome {
                "found" => r.stable_s.is_some_and(|s| s >= stable_at_s),
                "stable_up_to_max" => true,
                _ => false,
            })
            .count();
        let mut sorted: Vec<f64> = ok.iter().filter_map(|r| r.cct_s).collect();
        sorted.sort_by(f64::total_cmp);
        out.push(RobustResult {
            fault: super::fault_name(&spec.fault),
            controller: v.label(),
            samples,
            skipped,
            first_skip_reason,
            skip_reasons,
            stable_at_s,
            stable_share: if ok.is_empty() {
                0.0
            } else {
                stable as f64 / ok.len() as f64
            },
            non_monotone: ok.iter().filter(|r| r.outcome == "non_monotone").count(),
            cct_median_s: quantile(&sorted, 0.5),
            cct_p5_s: quantile(&sorted, 0.05),
            cct_p95_s: quantile(&sorted, 0.95),
            cct_s: cells
                .iter()
                .map(|c| c.as_ref().ok().and_then(|r| r.cct_s))
                .collect(),
            criterion: spec.criterion.as_str().into(),
            limit_deg: spec.limit_deg,
            horizon_s: spec.horizon_s,
            perturbation: p.clone(),
            seed,
        });
    }
    Ok(out)
}

impl RobustResult {
    /// One line for humans, with the criterion and horizon.
    pub fn sentence(&self) -> String {
        let ms = |x: Option<f64>| x.map_or("—".into(), |x| format!("{:.1}", x * 1e3));
        let skipped = if self.skipped == 0 {
            "0 skipped".to_string()
        } else {
            format!(
                "{} skipped: {}; first: {}",
                self.skipped,
                self.skip_reasons
                    .iter()
                    .map(|(cause, n)| format!("{n} by {cause}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                self.first_skip_reason.as_deref().unwrap_or("")
            )
        };
        format!(
            "{} / {}: {} samples ({skipped}), stable at {} ms in {:.0} %; CCT median {} ms, \
             5–95 % [{}, {}] ms{} [unstable when the {} angle ≥ {}°, {} s after the onset]",
            self.fault,
            self.controller,
            self.samples,
            self.stable_at_s * 1e3,
            100.0 * self.stable_share,
            ms(self.cct_median_s),
            ms(self.cct_p5_s),
            ms(self.cct_p95_s),
            if self.non_monotone > 0 {
                format!(", {} non-monotone", self.non_monotone)
            } else {
                String::new()
            },
            self.criterion,
            self.limit_deg,
            self.horizon_s
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perturbation_lists_parse_and_bad_ones_are_refused() {
        let p: Perturbation = "H=±20%, xd_p=+-0.2,load=10%".parse().unwrap();
        assert_eq!(
            p.items,
            vec![(Param::H, 0.2), (Param::XdP, 0.2), (Param::Load, 0.1)]
        );
        for bad in ["", "H", "H=±120%", "Q=5%", "H=5%,H=6%", "H=abc"] {
            assert!(bad.parse::<Perturbation>().is_err(), "{bad}");
        }
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 4.0], 0.5), Some(2.0));
        assert_eq!(quantile(&[1.0, 2.0, 3.0, 4.0], 0.95), Some(4.0));
        assert_eq!(quantile(&[], 0.5), None);
    }
}
