//! The machine and exciter table (CSV).
//!
//! Format: lines starting with `#` are comments; the first other line is the header
//! `gen,bus,H_s,D,xd,xd_p,xq,xq_p,Tdo_p_s,Tqo_p_s,KA,TA_s,exciter` (columns in any order,
//! each exactly once, no others); then one row per machine. Units: impedances in pu on
//! the system base (100 MVA), H in s on that base, D in pu power per (rad/s), time
//! constants in s. `exciter` is `none` (constant field voltage; KA, TA empty) or
//! `type2` (first-order IEEE Type-II exciter TA·dEfd/dt = −Efd + KA·(Vref + Vc − Vt)).
//! Several rows may name one bus: a bus with several in-service generators has one
//! machine per generator, the k-th row at the bus being the case's k-th in-service
//! generator there (`PowerSystem::new`).
//!
//! A case without dynamic data (a MATPOWER case) can instead get a table by rule,
//! [`MachineTable::classical_default`] (`[system] machines = "classical-default"`).

use std::path::Path;

use crate::SimError;

/// Exciter data of one machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExciterData {
    /// No exciter: the field voltage Efd stays at its initial value.
    None,
    /// First-order IEEE Type-II exciter: regulator gain KA [pu/pu] and time constant TA [s].
    Type2 { k_a: f64, t_a: f64 },
}

/// One machine's data, pu on the system base.
#[derive(Debug, Clone, PartialEq)]
pub struct MachineData {
    /// Name, e.g. `G3`.
    pub name: String,
    /// Terminal bus (external bus number).
    pub bus: u32,
    /// Inertia constant H [s] on the system base.
    pub h: f64,
    /// Damping D [pu power per rad/s]: swing term −D/(2H)·Δω.
    pub d: f64,
    /// Synchronous reactance x_d [pu].
    pub x_d: f64,
    /// Transient reactance x'_d [pu].
    pub x_d_prime: f64,
    /// Synchronous reactance x_q [pu].
    pub x_q: f64,
    /// Transient reactance x'_q [pu] as tabulated (the models take x'_q := x'_d).
    pub x_q_prime: f64,
    /// d-axis open-circuit transient time constant T'_do [s].
    pub t_do_prime: f64,
    /// q-axis open-circuit transient time constant T'_qo [s]; 0 = no q-axis circuit.
    pub t_qo_prime: f64,
    /// Exciter (the first-order Type-II or none; other exciters are devices).
    pub exciter: ExciterData,
    /// Device components ([`crate::device`]): at most one exciter (then `exciter` is
    /// [`ExciterData::None`]), one governor (none: constant Pm) and one stabilizer.
    pub devices: Vec<crate::device::DeviceData>,
}

/// Plausible ranges of the table's values (pu on the 100 MVA base, s), beyond any machine
/// (a large unit or an equivalent of a neighbouring system included: H = 500 s): a value
/// outside is refused with its line and column. H [s] (an infinite bus may be written as
/// a machine of very large H, e.g. 1e12 s):
pub const H_RANGE: (f64, f64) = (1e-3, 1e15);
/// Damping D [pu torque / pu speed] at most this (it scales with H: an infinite bus
/// written as a machine of very large H has a large D too).
pub const D_MAX: f64 = 1e15;
/// The damping rate D/(2H) at most this [1/s].
pub const DAMPING_RATE_MAX: f64 = 1e3;
/// Reactances x_d, x'_d, x_q, x'_q [pu].
pub const X_RANGE: (f64, f64) = (1e-6, 1e3);
/// Open-circuit time constants T'_do, T'_qo (when > 0) [s].
pub const T_RANGE: (f64, f64) = (1e-3, 1e4);
/// Regulator gain KA [pu/pu].
pub const KA_RANGE: (f64, f64) = (1e-6, 1e6);
/// Regulator time constant TA [s].
pub const TA_RANGE: (f64, f64) = (1e-4, 1e3);

/// A machine table: rows in file order (that order is the G-order of all outputs).
#[derive(Debug, Clone, PartialEq)]
pub struct MachineTable {
    /// Where the table came from (for messages).
    pub source: String,
    /// The machines.
    pub machines: Vec<MachineData>,
}

/// The rule of [`MachineTable::classical_default`]: classical machine data on each
/// machine's own base (`[system.classical_default]` in a design file). The defaults are
/// mid-range typical values of large thermal units: H = 5 s (P. Kundur, *Power System
/// Stability and Control*, McGraw-Hill 1994, §3.9: 2.5–6 s for two-pole and 4–10 s for
/// four-pole steam units, 2–4 s hydro) and x'_d = 0.3 pu (Kundur Table 4.2: 0.15–0.4 pu
/// for thermal, 0.2–0.5 pu for hydro units), D = 0.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClassicalDefaults {
    /// Inertia constant H [s] on the machine's base MBASE.
    #[serde(default = "default_h", rename = "H_s")]
    pub h_s: f64,
    /// Transient reactance x'_d [pu] on the machine's base MBASE.
    #[serde(default = "default_xd_p")]
    pub xd_p: f64,
    /// Damping D [pu power per rad/s] on the machine's base MBASE.
    #[serde(default, rename = "D")]
    pub d: f64,
    /// The largest loading |S_g|/S_m of a machine at the case's operating point [pu]:
    /// a machine whose MBASE is smaller than |S_g|/max_loading gets that base instead.
    #[serde(default = "default_max_loading")]
    pub max_loading: f64,
}

fn default_max_loading() -> f64 {
    1.0
}

fn default_h() -> f64 {
    5.0
}
fn default_xd_p() -> f64 {
    0.3
}

impl Default for ClassicalDefaults {
    fn default() -> Self {
        ClassicalDefaults {
            h_s: default_h(),
            xd_p: default_xd_p(),
            d: 0.0,
            max_loading: default_max_loading(),
        }
    }
}

impl ClassicalDefaults {
    /// Check the rule's values (finite, H and x'_d > 0, D ≥ 0, max_loading in (0, 10]),
    /// naming the key.
    pub fn validate(&self) -> Result<(), SimError> {
        for (key, v, ok) in [
            ("H_s", self.h_s, self.h_s > 0.0),
            ("xd_p", self.xd_p, self.xd_p > 0.0),
            ("D", self.d, self.d >= 0.0),
            (
                "max_loading",
                self.max_loading,
                self.max_loading > 0.0 && self.max_loading <= 10.0,
            ),
        ] {
            if !(v.is_finite() && ok) {
                return Err(SimError::InvalidSetting {
                    key: format!("system.classical_default.{key}"),
                    value: v.to_string(),
                    reason: match key {
                        "D" => "must be finite and ≥ 0".into(),
                        "max_loading" => "must be within (0, 10] pu".into(),
                        _ => "must be finite and > 0".into(),
                    },
                });
            }
        }
        Ok(())
    }
}

const COLUMNS: [&str; 13] = [
    "gen", "bus", "H_s", "D", "xd", "xd_p", "xq", "xq_p", "Tdo_p_s", "Tqo_p_s", "KA", "TA_s",
    "exciter",
];

impl MachineTable {
    /// Read a machine table file.
    pub fn from_csv_file(path: &Path) -> Result<Self, SimError> {
        let text = std::fs::read_to_string(path).map_err(|e| SimError::Io {
            file: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_csv_str(&text, &path.display().to_string())
    }

    /// Parse a machine table; `source` names it in error messages.
    pub fn from_csv_str(text: &str, source: &str) -> Result<Self, SimError> {
        // Comments, a byte-order mark and the header: crate::csv_table.
        let err = |line: usize, field: &str, value: &str, reason: String| {
            crate::csv_table::table_err(source, line, field, value, reason)
        };
        let table = crate::csv_table::read(text, source, &COLUMNS)?;
        let header_line = table.header_line;
        let mut machines: Vec<MachineData> = Vec::new();
        let mut names = std::collections::HashSet::new();
        for (line, cells) in table.rows {
            let cell = |name: &str| cells[COLUMNS.iter().position(|c| *c == name).unwrap()];
            let num = |name: &str| -> Result<f64, SimError> {
                let v = cell(name);
                let x: f64 = v
                    .parse()
                    .map_err(|_| err(line, name, v, "not a number".into()))?;
                if !x.is_finite() {
                    return Err(err(line, name, v, "not a finite number".into()));
                }
                Ok(x)
            };
            let positive = |name: &str, what: &str| -> Result<f64, SimError> {
                let x = num(name)?;
                if x <= 0.0 {
                    return Err(err(line, name, cell(name), format!("{what} must be > 0")));
                }
                Ok(x)
            };
            // A value > 0 but outside the range any machine has (on the 100 MVA base) is
            // a typo or a unit slip; it would fail later without naming the column (an
            // equilibrium residual of 1e284, a step size that collapses).
            let plausible = |name: &str, what: &str, lo: f64, hi: f64, unit: &str| {
                let x = positive(name, what)?;
                if !(lo..=hi).contains(&x) {
                    return Err(err(
                        line,
                        name,
                        cell(name),
                        format!(
                            "{what} must be within [{lo:e}, {hi:e}] {unit} (outside any \
                             machine's range on the 100 MVA base: a typo or a unit slip?)"
                        ),
                    ));
                }
                Ok(x)
            };
            let name = cell("gen").to_string();
            if name.is_empty() {
                return Err(err(line, "gen", "", "empty machine name".into()));
            }
            if !names.insert(name.clone()) {
                return Err(err(line, "gen", &name, "duplicate machine name".into()));
            }
            let bus_text = cell("bus");
            let bus: u32 = bus_text
                .parse()
                .map_err(|_| err(line, "bus", bus_text, "not a bus number".into()))?;
            let h = plausible("H_s", "the inertia constant H", H_RANGE.0, H_RANGE.1, "s")?;
            let d = num("D")?;
            if !(0.0..=D_MAX).contains(&d) {
                return Err(err(
                    line,
                    "D",
                    cell("D"),
                    format!("damping must be within [0, {D_MAX:e}] pu torque / pu speed"),
                ));
            }
            // The damping's own rate D/(2H) (dΔω/dt = −D/(2H)·Δω + …) beyond any machine's:
            // an explicit integrator would need steps far below a millisecond.
            if d / (2.0 * h) > DAMPING_RATE_MAX {
                return Err(err(
                    line,
                    "D",
                    cell("D"),
                    format!(
                        "D / 2H = {:.3e} 1/s with H = {} s: at most {DAMPING_RATE_MAX:e} 1/s \
                         (a damping time 2H/D below 1 ms; machines have seconds)",
                        d / (2.0 * h),
                        crate::error::readable_value(h)
                    ),
                ));
            }
            let x_d = plausible("xd", "x_d", X_RANGE.0, X_RANGE.1, "pu")?;
            let x_d_prime = plausible("xd_p", "x'_d", X_RANGE.0, X_RANGE.1, "pu")?;
            let x_q = plausible("xq", "x_q", X_RANGE.0, X_RANGE.1, "pu")?;
            let x_q_prime = plausible("xq_p", "x'_q", X_RANGE.0, X_RANGE.1, "pu")?;
            if x_d_prime > x_d {
                return Err(err(
                    line,
                    "xd_p",
                    cell("xd_p"),
                    format!("x'_d must not exceed x_d = {x_d}"),
                ));
            }
            let t_do_prime = plausible(
                "Tdo_p_s",
                "the time constant T'_do",
                T_RANGE.0,
                T_RANGE.1,
                "s",
            )?;
            let t_qo_prime = num("Tqo_p_s")?;
            if t_qo_prime < 0.0 {
                return Err(err(
                    line,
                    "Tqo_p_s",
                    cell("Tqo_p_s"),
                    "the time constant T'_qo must be ≥ 0 (0: no q-axis circuit)".into(),
                ));
            }
            if t_qo_prime > 0.0 && !(T_RANGE.0..=T_RANGE.1).contains(&t_qo_prime) {
                return Err(err(
                    line,
                    "Tqo_p_s",
                    cell("Tqo_p_s"),
                    format!(
                        "the time constant T'_qo must be 0 (no q-axis circuit) or within \
                         [{:e}, {:e}] s",
                        T_RANGE.0, T_RANGE.1
                    ),
                ));
            }
            if t_qo_prime > 0.0 && x_d_prime > x_q {
                return Err(err(
                    line,
                    "xq",
                    cell("xq"),
                    format!("x_q must be ≥ x'_q := x'_d = {x_d_prime} for a two-axis machine"),
                ));
            }
            let exciter = match cell("exciter") {
                "none" => {
                    for c in ["KA", "TA_s"] {
                        if !cell(c).is_empty() {
                            return Err(err(
                                line,
                                c,
                                cell(c),
                                "must be empty for a machine without exciter".into(),
                            ));
                        }
                    }
                    ExciterData::None
                }
                "type2" => ExciterData::Type2 {
                    k_a: plausible(
                        "KA",
                        "the regulator gain KA",
                        KA_RANGE.0,
                        KA_RANGE.1,
                        "pu/pu",
                    )?,
                    t_a: plausible("TA_s", "the time constant TA", TA_RANGE.0, TA_RANGE.1, "s")?,
                },
                other => {
                    return Err(err(
                        line,
                        "exciter",
                        other,
                        "unknown exciter (expected `none` or `type2`)".into(),
                    ));
                }
            };
            machines.push(MachineData {
                name,
                bus,
                h,
                d,
                x_d,
                x_d_prime,
                x_q,
                x_q_prime,
                t_do_prime,
                t_qo_prime,
                exciter,
                devices: Vec::new(),
            });
        }
        if machines.is_empty() {
            return Err(err(
                header_line,
                "rows",
                "",
                "the table has a header but no machine".into(),
            ));
        }
        Ok(MachineTable {
            source: source.to_string(),
            machines,
        })
    }

    /// A classical machine for every in-service generator of `network`, by the rule
    /// `rule` (for cases without dynamic data, `[system] machines = "classical-default"`):
    ///
    /// - name `G<bus>-<k>`: the generator is the k-th (from 1) row of the case's generator
    ///   table at that bus, out-of-service rows counted — so a name does not change when
    ///   another generator is switched in or out;
    /// - the machine's base S_m [MVA] = max(MBASE, |PG + j QG| / `max_loading`), with
    ///   MBASE (gen column 7) replaced by the system base `baseMVA` where it is 0 or
    ///   absent (MATPOWER's own default for MBASE): a machine is never rated below its
    ///   own operating point (the PEGASE cases write MBASE = 100 MVA for units of up to
    ///   3.4 GW, which on that base would have a tiny inertia);
    /// - H [s] and x'_d [pu] of `rule`, given on S_m, converted to the system base S_b:
    ///   H_sys = H·S_m/S_b, x'_sys = x'_d·S_b/S_m, D_sys = D·S_m/S_b;
    /// - x_d = x_q = x'_q := x'_d, T'_qo = 0, no exciter (a classical machine reads H, D
    ///   and x'_d only; T'_do is set to 1 s and unused).
    ///
    /// A converted value outside the table's plausible ranges ([`H_RANGE`],
    /// [`X_RANGE`]) is refused naming the generator's line and its MBASE.
    pub fn classical_default(
        network: &excite_grid::Network,
        rule: &ClassicalDefaults,
    ) -> Result<Self, SimError> {
        rule.validate()?;
        let source = format!("{} (classical-default machines)", network.source());
        let s_b = network.base_mva;
        let mut count: std::collections::HashMap<u32, usize> = std::collections::HashMap::new();
        let mut machines = Vec::new();
        for (g, gen_) in network.gens.iter().enumerate() {
            let k = count.entry(gen_.bus).or_insert(0);
            *k += 1;
            if !gen_.in_service {
                continue;
            }
            let s_m = if gen_.mbase > 0.0 { gen_.mbase } else { s_b }
                .max(gen_.pg.hypot(gen_.qg) / rule.max_loading);
            let (h, x, d) = (
                rule.h_s * s_m / s_b,
                rule.xd_p * s_b / s_m,
                rule.d * s_m / s_b,
            );
            let name = format!("G{}-{}", gen_.bus, k);
            let out_of_range = |what: &str, v: f64, (lo, hi): (f64, f64)| SimError::MachineTable {
                file: network.source().to_string(),
                line: network.gen_line(g),
                field: "mpc.gen column 7 (MBASE)".into(),
                value: gen_.mbase.to_string(),
                reason: format!(
                    "generator {name}: {what} on the {s_b} MVA system base is {v:e}, outside \
                     [{lo:e}, {hi:e}] (machine base {s_m} MVA)"
                ),
            };
            if !(H_RANGE.0..=H_RANGE.1).contains(&h) {
                return Err(out_of_range("H", h, H_RANGE));
            }
            if !(X_RANGE.0..=X_RANGE.1).contains(&x) {
                return Err(out_of_range("x'_d", x, X_RANGE));
            }
            machines.push(MachineData {
                name,
                bus: gen_.bus,
                h,
                d,
                x_d: x,
                x_d_prime: x,
                x_q: x,
                x_q_prime: x,
                t_do_prime: 1.0,
                t_qo_prime: 0.0,
                exciter: ExciterData::None,
                devices: Vec::new(),
            });
        }
        if machines.is_empty() {
            return Err(SimError::MachineMatch {
                file: source,
                reason: format!("network `{}` has no in-service generator", network.name),
            });
        }
        Ok(MachineTable { source, machines })
    }

    /// Index of a machine by name.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.machines.iter().position(|m| m.name == name)
    }

    /// The table in its CSV format (header and one row per machine, numbers in
    /// shortest round-trip form): [`Self::from_csv_str`] reads back the same machines
    /// (their devices, which come from the controls table, aside).
    pub fn to_csv(&self) -> String {
        let mut out = COLUMNS.join(",");
        out.push('\n');
        for m in &self.machines {
            let (ka, ta, exciter) = match m.exciter {
                ExciterData::None => (String::new(), String::new(), "none"),
                ExciterData::Type2 { k_a, t_a } => (k_a.to_string(), t_a.to_string(), "type2"),
            };
            out.push_str(&format!(
                "{},{},{},{},{},{},{},{},{},{},{ka},{ta},{exciter}\n",
                m.name,
                m.bus,
                m.h,
                m.d,
                m.x_d,
                m.x_d_prime,
                m.x_q,
                m.x_q_prime,
                m.t_do_prime,
                m.t_qo_prime
            ));
        }
        out
    }

    /// Check every machine against the rules of the table's reader — the same code: the
    /// table is written with [`Self::to_csv`] and read back — for data changed after it
    /// was read (a Monte Carlo sample). The error ([`SimError::DeviceParameter`]) names
    /// the machine, the column, its value and the rule.
    pub fn validate(&self) -> Result<(), SimError> {
        match Self::from_csv_str(&self.to_csv(), &self.source) {
            Ok(_) => Ok(()),
            Err(SimError::MachineTable {
                line,
                field,
                value,
                reason,
                ..
            }) => {
                // Line 1 is the header, line k + 2 machine k.
                let machine = line
                    .checked_sub(2)
                    .and_then(|k| self.machines.get(k))
                    .map_or_else(|| "?".to_string(), |m| m.name.clone());
                Err(SimError::DeviceParameter {
                    machine,
                    device: "machine table",
                    parameter: COLUMNS
                        .iter()
                        .find(|c| **c == field)
                        .copied()
                        .unwrap_or("(row)"),
                    value: value.parse().unwrap_or(f64::NAN),
                    reason,
                })
            }
            Err(e) => Err(e),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEADER: &str = "gen,bus,H_s,D,xd,xd_p,xq,xq_p,Tdo_p_s,Tqo_p_s,KA,TA_s,exciter\n";

    #[test]
    fn parses_rows_and_comments() {
        let text = format!(
            "# comment\n{HEADER}G1,39,500,0,0.02,0.006,0.019,0.008,7,0.7,,,none\n\
             G2,31,30.3,0,0.295,0.0697,0.282,0.17,6.56,1.5,6.2,0.05,type2\n"
        );
        let t = MachineTable::from_csv_str(&text, "m.csv").unwrap();
        assert_eq!(t.machines.len(), 2);
        assert_eq!(t.machines[1].bus, 31);
        assert_eq!(
            t.machines[1].exciter,
            ExciterData::Type2 {
                k_a: 6.2,
                t_a: 0.05
            }
        );
        assert_eq!(t.machines[0].exciter, ExciterData::None);
    }

    #[test]
    fn rejects_bad_values_with_line_and_column() {
        let cases = [
            (
                "G1,39,-5,0,0.02,0.006,0.019,0.008,7,0.7,,,none",
                "H_s",
                "-5",
            ),
            (
                "G1,39,5,0,0.02,0.006,0.019,0.008,-7,0.7,,,none",
                "Tdo_p_s",
                "-7",
            ),
            (
                "G1,39,5,0,0.02,0.006,0.019,0.008,7,-0.7,,,none",
                "Tqo_p_s",
                "-0.7",
            ),
            (
                "G1,39,5,0,0.02,0.006,0.019,0.008,7,0.7,5,-1,type2",
                "TA_s",
                "-1",
            ),
            (
                "G1,39,5,0,0.02,0.006,0.019,0.008,7,0.7,,,dc1a",
                "exciter",
                "dc1a",
            ),
            ("G1,39,5,0,abc,0.006,0.019,0.008,7,0.7,,,none", "xd", "abc"),
            ("G1,x,5,0,0.02,0.006,0.019,0.008,7,0.7,,,none", "bus", "x"),
            // Positive, but outside any machine's range (they failed late, unnamed).
            (
                "G1,39,1e-300,0,0.02,0.006,0.019,0.008,7,0.7,,,none",
                "H_s",
                "1e-300",
            ),
            (
                "G1,39,5,0,0.02,0.006,0.019,0.008,1e-300,0.7,,,none",
                "Tdo_p_s",
                "1e-300",
            ),
            (
                "G1,39,5,0,0.02,0.006,0.019,0.008,7,1e-9,,,none",
                "Tqo_p_s",
                "1e-9",
            ),
            (
                "G1,39,5,0,0.02,0.006,0.019,0.008,7,0.7,5,1e-300,type2",
                "TA_s",
                "1e-300",
            ),
            (
                "G1,39,5,0,0.02,0.006,0.019,0.008,7,0.7,1e12,0.05,type2",
                "KA",
                "1e12",
            ),
            (
                "G1,39,5,0,1e300,0.006,0.019,0.008,7,0.7,,,none",
                "xd",
                "1e300",
            ),
            // D/(2H) = 1e8 1/s: a run failed after 29 s on the step budget.
            (
                "G1,39,5,1e9,0.02,0.006,0.019,0.008,7,0.7,,,none",
                "D",
                "1e9",
            ),
        ];
        for (row, field, value) in cases {
            let e = MachineTable::from_csv_str(&format!("{HEADER}{row}\n"), "m.csv").unwrap_err();
            match &e {
                SimError::MachineTable {
                    file,
                    line,
                    field: f,
                    value: v,
                    ..
                } => {
                    assert_eq!((file.as_str(), *line), ("m.csv", 2), "{e}");
                    assert_eq!((f.as_str(), v.as_str()), (field, value), "{e}");
                }
                other => panic!("unexpected error {other}"),
            }
        }
    }

    #[test]
    fn written_tables_read_back_and_changed_data_are_judged_by_the_same_rules() {
        let text = std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../designs/ieee39/machines.csv"),
        )
        .unwrap();
        let t = MachineTable::from_csv_str(&text, "machines.csv").unwrap();
        let back = MachineTable::from_csv_str(&t.to_csv(), "machines.csv").unwrap();
        assert_eq!(back, t);
        assert!(t.validate().is_ok());
        let mut bad = t.clone();
        bad.machines[0].x_d = 0.002; // G1: x'_d = 0.006
        let e = bad.validate().unwrap_err().to_string();
        assert!(
            e.contains("machine G1")
                && e.contains("`xd_p` = 0.006")
                && e.contains("x'_d must not exceed x_d = 0.002"),
            "{e}"
        );
    }

    #[test]
    fn rejects_bad_header() {
        let e = MachineTable::from_csv_str("gen,bus\nG1,1\n", "m.csv").unwrap_err();
        assert!(e.to_string().contains("missing column"), "{e}");
        let e = MachineTable::from_csv_str(&HEADER.replace("KA", "K_A"), "m.csv").unwrap_err();
        assert!(e.to_string().contains("unknown column"), "{e}");
        let e = MachineTable::from_csv_str("# only comments\n", "m.csv").unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
    }
}
