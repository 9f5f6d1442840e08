//! PSS tuning by phase compensation of the exciter–generator–power system path (GEP)
//! at the machine's local mode, and a gain from a stated damping target — the
//! practitioner's procedure (Larsen & Swann, IEEE Trans. PAS-100(6), 1981; Kundur,
//! *Power System Stability and Control*, §17.3).
//!
//! 1. **Local mode** of machine k: the electromechanical eigenvalue (0.1–2.5 Hz) of the
//!    AVR-only linearization in which machine k's speed participates most.
//! 2. **GEP(s) = ΔPe_k/ΔVs_k** with every rotor locked (δ and Δω of all machines held:
//!    the P-Vr characteristic), from the exact (AD) linearization:
//!    GEP(jω) = C_R (jωI − A_RR)⁻¹ B_R, R = the non-mechanical states, B = ∂f/∂Vs_k
//!    (the exciter's summing junction), C = ∂Pe_k/∂x.
//! 3. **Phase compensation** at the local mode's frequency ω_m: two equal lead-lag stages
//!    supply φ_c = −(∠GEP(jω_m) + ∠washout(jω_m)), each φ_c/2:
//!    α = (1 + sin(φ_c/2))/(1 − sin(φ_c/2)), T2 = T4 = 1/(ω_m √α), T1 = T3 = α·T2, so
//!    the compensated path GEP·washout·lead-lag² has phase 0 at ω_m (pure damping torque);
//!    a stage supplies at most 75° (the rest stays uncompensated, and is reported).
//! 4. **Gain**: the smallest K at which the local mode (tracked continuously in K from
//!    K = 0) reaches the damping ratio target (K = 0 if it has it without a PSS); if no
//!    K up to `k_max` reaches it, the K of the largest damping, reported as such.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use num_dual::Dual64;
use serde::Serialize;

use excite_sim::SimError;
use excite_sim::analysis::{ModalOptions, jacobian, plant_modes};
use excite_sim::device::DeviceData;
use excite_sim::device::pss1a::{Pss1aParams, PssInput};
use excite_sim::machine_table::MachineData;
use excite_sim::model::{ModelOptions, NetworkSolution, PlantModel, TerminalPoint};
use excite_sim::network::NetworkPhase;

/// Settings of the tuning (validated by [`TuningSettings::validate`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TuningSettings {
    /// Damping ratio target of the local mode (0 < ζ < 1).
    pub zeta_target: f64,
    /// Washout time constant Tw [s].
    pub t_w: f64,
    /// Output limits [VSMIN, VSMAX] [pu].
    pub limits: (f64, f64),
    /// Largest gain tried [pu/pu].
    pub k_max: f64,
}

impl Default for TuningSettings {
    fn default() -> Self {
        TuningSettings {
            zeta_target: 0.15,
            t_w: 10.0,
            limits: (-0.1, 0.1),
            k_max: 200.0,
        }
    }
}

impl TuningSettings {
    /// Check the settings; errors name the option of `excite tune-pss` that sets each
    /// (`--zeta`, `--tw`, `--limit`: a design file has no PSS settings, the `pss`
    /// variant uses the defaults).
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |key: &str, value: String, reason: &str| SimError::InvalidSetting {
            key: key.into(),
            value,
            reason: reason.into(),
        };
        let v = excite_sim::error::readable_value;
        if !(self.zeta_target > 0.0 && self.zeta_target < 1.0) {
            return Err(bad(
                "--zeta",
                v(self.zeta_target),
                "the damping ratio target must be in (0, 1)",
            ));
        }
        if !(self.t_w.is_finite() && (0.1..=100.0).contains(&self.t_w)) {
            return Err(bad(
                "--tw",
                v(self.t_w),
                "must be a washout time constant in [0.1, 100] s (it passes the \
                 electromechanical modes, 0.1–2.5 Hz, only when Tw is not too short)",
            ));
        }
        let (lo, hi) = self.limits;
        if !(lo.is_finite() && hi.is_finite() && lo < 0.0 && hi > 0.0 && -lo <= 1.0 && hi <= 1.0) {
            // `--limit L` sets [−L, L].
            let value = if lo == -hi {
                v(hi)
            } else {
                format!("[{}, {}]", v(lo), v(hi))
            };
            return Err(bad(
                "--limit",
                value,
                "the PSS output limit must be in (0, 1] pu (|Vs| ≤ limit; stabilizers are \
                 limited to a few tenths of a pu)",
            ));
        }
        if !(self.k_max.is_finite() && self.k_max > 0.0) {
            return Err(bad(
                "k_max (largest PSS gain tried)",
                v(self.k_max),
                "must be a finite number > 0",
            ));
        }
        Ok(())
    }
}

/// The tuning of one machine's PSS.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PssTuning {
    /// Machine name.
    pub machine: String,
    /// The local mode without this PSS (σ [1/s], ω [rad/s]).
    pub mode_before: (f64, f64),
    /// Its damping ratio.
    pub zeta_before: f64,
    /// Participation of the machine's speed in it.
    pub participation: f64,
    /// ∠GEP(jω_m) [deg].
    pub gep_phase_deg: f64,
    /// |GEP(jω_m)| [pu/pu].
    pub gep_gain: f64,
    /// Phase supplied by the two lead-lags at ω_m [deg].
    pub compensation_deg: f64,
    /// The tuned parameters.
    pub params: Pss1aParams,
    /// The local mode with the PSS at the tuned gain (σ, ω).
    pub mode_after: (f64, f64),
    /// Its damping ratio.
    pub zeta_after: f64,
    /// Whether the target was reached.
    pub target_reached: bool,
    /// Frequency response of the path for the report: (f [Hz], ∠GEP [deg], ∠(PSS·GEP)
    /// [deg]) on 0.1–3 Hz.
    pub phase_curve: Vec<(f64, f64, f64)>,
}

/// The pre-disturbance network and the machines' terminal points: what a plant is
/// initialised from.
pub struct OperatingPoint<'a> {
    pub options: &'a ModelOptions,
    pub phase: &'a NetworkPhase,
    pub terminals: &'a [TerminalPoint],
}

impl OperatingPoint<'_> {
    fn plant(&self, machines: &[MachineData]) -> Result<(PlantModel, Vec<f64>), SimError> {
        PlantModel::initialize(
            machines,
            self.options,
            vec![self.phase.clone()],
            self.terminals,
        )
    }
}

/// Tune a PSS1A (speed input) on each of `targets` in turn, each with the PSS already
/// tuned on the previous ones in place (sequential tuning). Returns the machine table
/// with the stabilizers (none on a machine whose local mode has the target damping
/// without one: its tuning says K = 0) and the tunings.
pub fn tune_pss(
    op: &OperatingPoint,
    machines: &[MachineData],
    targets: &[usize],
    settings: &TuningSettings,
) -> Result<(Vec<MachineData>, Vec<PssTuning>), SimError> {
    settings.validate()?;
    let mut table = machines.to_vec();
    let mut out = Vec::new();
    for &k in targets {
        let tuning = tune_one(op, &table, k, settings)?;
        // A machine whose mode needs no gain (K = 0) gets no stabilizer.
        if tuning.params.k != 0.0 {
            table[k].devices.push(DeviceData::Pss1a(tuning.params));
        }
        out.push(tuning);
    }
    Ok((table, out))
}

fn tune_one(
    op: &OperatingPoint,
    table: &[MachineData],
    k: usize,
    settings: &TuningSettings,
) -> Result<PssTuning, SimError> {
    let name = table[k].name.clone();
    let fail = |reason: String| SimError::DeviceInit {
        machine: name.clone(),
        device: "PSS1A tuning".into(),
        reason,
    };
    let (model, x0) = op.plant(table)?;
    if model.first_order_field(k).is_none() {
        return Err(fail(
            "the tuning linearizes the stabilizer input at a first-order Type-II exciter; \
             this machine has none"
                .into(),
        ));
    }
    // 1. The local mode.
    let analysis = plant_modes(&model, &x0, &ModalOptions { top: usize::MAX })
        .map_err(|e| fail(format!("modal analysis: {e}")))?;
    let speed = format!(
        "{name}.{}",
        model
            .layout()
            .name(model.layout().machines[k].dw)
            .rsplit('.')
            .next()
            .unwrap_or("dw")
    );
    let mut best: Option<(Complex64, f64)> = None;
    for m in &analysis.modes {
        if !(m.im > 0.0 && (0.1..=2.5).contains(&m.freq_hz)) {
            continue;
        }
        let p = m
            .participation
            .iter()
            .find(|q| q.state == speed)
            .map_or(0.0, |q| q.p);
        if best.is_none_or(|(_, q)| p > q) {
            best = Some((Complex64::new(m.re, m.im), p));
        }
    }
    let (mode, participation) = best.ok_or_else(|| {
        fail("no electromechanical mode (0.1–2.5 Hz) at the operating point".into())
    })?;
    let w_m = mode.im;
    // 2. GEP with all rotors locked.
    let gep = Gep::new(&model, &x0, k);
    let g = gep.at(w_m);
    // 3. Phase compensation.
    let washout = |w: f64| {
        let s = Complex64::new(0.0, w * settings.t_w);
        s / (s + 1.0)
    };
    let phi_c = -(g.arg() + washout(w_m).arg());
    // Two stages give at most 2 × 75° in practice: beyond that the path is
    // under-compensated by the rest, which `compensation_deg` shows.
    let half = (0.5 * phi_c).clamp(-75f64.to_radians(), 75f64.to_radians());
    let alpha = (1.0 + half.sin()) / (1.0 - half.sin());
    let t2 = 1.0 / (w_m * alpha.sqrt());
    let t1 = alpha * t2;
    let mut params = Pss1aParams {
        input: PssInput::Speed,
        k: 0.0,
        t_w: settings.t_w,
        t1,
        t2,
        t3: t1,
        t4: t2,
        vs_min: settings.limits.0,
        vs_max: settings.limits.1,
    };
    let pss = |w: f64, p: &Pss1aParams| {
        let s = Complex64::new(0.0, w);
        washout(w) * ((s * p.t1 + 1.0) / (s * p.t2 + 1.0)) * ((s * p.t3 + 1.0) / (s * p.t4 + 1.0))
    };
    // 4. Gain: continuation of the local mode in K.
    let zeta = |l: Complex64| -l.re / l.norm();
    let mode_at = |kk: f64, prev: Complex64| -> Result<Complex64, SimError> {
        let mut t = table.to_vec();
        t[k].devices
            .push(DeviceData::Pss1a(Pss1aParams { k: kk, ..params }));
        let (m, x) = op.plant(&t)?;
        let values = jacobian(&m, &x).complex_eigenvalues();
        Ok(values
            .iter()
            .copied()
            .min_by(|a, b| (a - prev).norm().total_cmp(&(b - prev).norm()))
            .expect("a plant has states"))
    };
    let mut prev = mode;
    let mut k_prev = 0.0;
    let mut k_best = (0.0, zeta(mode), mode);
    let mut reached = None;
    // A local mode already damped to the target needs no gain: K = 0 (the search would
    // start from a PSS that barely couples, whose equal lead-lag poles make the
    // Jacobian defective).
    let mut kk = if zeta(mode) >= settings.zeta_target {
        f64::INFINITY
    } else {
        0.25
    };
    while kk <= settings.k_max {
        let l = mode_at(kk, prev)?;
        if zeta(l) > k_best.1 {
            k_best = (kk, zeta(l), l);
        }
        if zeta(l) >= settings.zeta_target {
            reached = Some((k_prev, kk, prev, l));
            break;
        }
        prev = l;
        k_prev = kk;
        kk *= 1.15;
    }
    let (k_final, l_final) = match reached {
        Some((mut lo, mut hi, mut l_lo, mut l_hi)) => {
            for _ in 0..30 {
                let mid = 0.5 * (lo + hi);
                let l = mode_at(mid, l_lo)?;
                if zeta(l) >= settings.zeta_target {
                    hi = mid;
                    l_hi = l;
                } else {
                    lo = mid;
                    l_lo = l;
                }
                if hi - lo < 1e-4 * hi {
                    break;
                }
            }
            (hi, l_hi)
        }
        None => (k_best.0, k_best.2),
    };
    params.k = k_final;
    let phase_curve = (0..=58)
        .map(|i| {
            let f = 0.1 + 0.05 * i as f64;
            let w = 2.0 * std::f64::consts::PI * f;
            let gw = gep.at(w);
            (
                f,
                gw.arg().to_degrees(),
                (gw * pss(w, &params)).arg().to_degrees(),
            )
        })
        .collect();
    Ok(PssTuning {
        machine: name.clone(),
        mode_before: (mode.re, mode.im),
        zeta_before: zeta(mode),
        participation,
        gep_phase_deg: g.arg().to_degrees(),
        gep_gain: g.norm(),
        compensation_deg: (pss(w_m, &params) / washout(w_m)).arg().to_degrees(),
        params,
        mode_after: (l_final.re, l_final.im),
        zeta_after: zeta(l_final),
        target_reached: reached.is_some() || zeta(l_final) >= settings.zeta_target,
        phase_curve,
    })
}

/// The GEP of machine k: the locked-rotor linearization (A_RR, B_R, C_R).
struct Gep {
    a: DMatrix<f64>,
    b: DVector<f64>,
    c: DVector<f64>,
}

impl Gep {
    fn new(model: &PlantModel, x0: &[f64], k: usize) -> Self {
        let n = x0.len();
        let a_full = jacobian(model, x0);
        let mut mech = vec![false; n];
        for s in &model.layout().machines {
            mech[s.delta] = true;
            mech[s.dw] = true;
        }
        let keep: Vec<usize> = (0..n).filter(|&i| !mech[i]).collect();
        // B = ∂f/∂Vs_k: the stabilizer signal enters where Vc does (Type-II) or through
        // the device exciter's Vs; perturb with a PSS-less evaluation of both.
        let b_full = input_column(model, x0, k);
        // C = ∂Pe_k/∂x.
        let mut c_full = vec![0.0; n];
        let mut xd: Vec<Dual64> = x0.iter().map(|&v| Dual64::from(v)).collect();
        let mut sol = NetworkSolution::<Dual64>::new(model.n_machines());
        for j in 0..n {
            xd[j].eps = 1.0;
            model.solve_network(&xd, &mut sol);
            c_full[j] = sol.p_e[k].eps;
            xd[j].eps = 0.0;
        }
        let r = keep.len();
        Gep {
            a: DMatrix::from_fn(r, r, |i, j| a_full[(keep[i], keep[j])]),
            b: DVector::from_fn(r, |i, _| b_full[keep[i]]),
            c: DVector::from_fn(r, |i, _| c_full[keep[i]]),
        }
    }

    /// GEP(jω) = C (jωI − A)⁻¹ B.
    fn at(&self, w: f64) -> Complex64 {
        let r = self.a.nrows();
        let m = DMatrix::<Complex64>::from_fn(r, r, |i, j| {
            let d = if i == j {
                Complex64::new(0.0, w)
            } else {
                Complex64::new(0.0, 0.0)
            };
            d - self.a[(i, j)]
        });
        let rhs = DVector::<Complex64>::from_fn(r, |i, _| Complex64::new(self.b[i], 0.0));
        let Some(v) = m.lu().solve(&rhs) else {
            return Complex64::new(f64::NAN, f64::NAN);
        };
        (0..r).map(|i| v[i] * self.c[i]).sum()
    }
}

/// ∂f/∂Vs_k at x0: at a Type-II exciter Vs adds to Vc, so this is ∂f/∂Vc_k (one dual
/// pass).
fn input_column(model: &PlantModel, x0: &[f64], k: usize) -> Vec<f64> {
    let n = x0.len();
    let xd: Vec<Dual64> = x0.iter().map(|&v| Dual64::from(v)).collect();
    let mut vc = vec![Dual64::from(0.0); model.n_machines()];
    vc[k].eps = 1.0;
    let mut dx = vec![Dual64::from(0.0); n];
    let mut sol = NetworkSolution::new(model.n_machines());
    model.rhs_generic_with(&xd, &vc, &mut dx, &mut sol);
    dx.iter().map(|d| d.eps).collect()
}
