//! The machine and exciter table (CSV).
//!
//! Format: lines starting with `#` are comments; the first other line is the header
//! `gen,bus,H_s,D,xd_p,xd,Tdo_p_s,xq,xq_p,Tqo_p_s,KA,TA_s,exciter` (columns in any order,
//! each at most once, no others); then one row per machine. The parameter columns are
//! the machine models' declarations ([`crate::machine::table_params`]: the shaft's `H_s`
//! [s], `D` [pu torque / pu speed], then every registered model's — classical `xd_p`;
//! one-axis `xd`, `Tdo_p_s`; two-axis `xq`, `xq_p`, `Tqo_p_s` — reactances in pu on the
//! 100 MVA system base, times in s), each read and checked against its declared range;
//! a column with a declared default may be left out of the header (`D` = 0: no damping,
//! `Tqo_p_s` = 0: no q-axis circuit), a present cell is never replaced. The rules between
//! parameters are the models' own ([`crate::machine::MachineFamily::check`]: x'_d ≤ x_d,
//! x_q ≥ x'_d with T'_qo > 0, D/2H ≤ 1000 1/s). `exciter` is `none` (constant field
//! voltage; KA, TA_s empty) or `type2`: the machine gets a [`crate::device::type2`]
//! device (first-order IEEE Type-II exciter TA·dEfd/dt = −Efd + KA·(Vref + Vc − Vt),
//! limited to the design's `efd_limits`) with KA [pu/pu] and TA = TA_s [s]. A bad value
//! is an error naming the file, line, column and value.
//!
//! Several rows may name one bus: a bus with several in-service generators has one
//! machine per generator, the k-th row at the bus being the case's k-th in-service
//! generator there (`PowerSystem::new`).
//!
//! A case without dynamic data (a MATPOWER case) can instead get a table by rule,
//! [`MachineTable::classical_default`] (`[system] machines = "classical-default"`).

use std::path::Path;

use crate::SimError;
use crate::device::{DeviceData, Type2Params};

pub use crate::machine::{D_MAX, DAMPING_RATE_MAX, H_RANGE, MachineData, T_RANGE, X_RANGE};
use crate::machine::{MachineParam, check_all, table_params};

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

/// The columns that are not machine-model parameters: the machine, and its TYPE2
/// exciter's (`exciter` = `none` | `type2`, with KA [pu/pu] and TA_s [s]).
const ID_COLUMNS: [&str; 2] = ["gen", "bus"];
const EXCITER_COLUMNS: [&str; 3] = ["KA", "TA_s", "exciter"];
/// The optional last column: the machine's model (`classical`, `one-axis`, `two-axis`;
/// absent or empty: the design's `[system] machine_model`).
const MODEL_COLUMN: &str = "model";

/// Every column of the table, in the order [`MachineTable::to_csv`] writes them: `gen`,
/// `bus`, the declared machine parameters ([`crate::machine::table_params`]), the
/// exciter's.
pub fn columns() -> Vec<&'static str> {
    let params = table_params();
    ID_COLUMNS
        .iter()
        .copied()
        .chain(params.iter().map(|p| p.column))
        .chain(EXCITER_COLUMNS)
        .chain([MODEL_COLUMN])
        .collect()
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
        let params = table_params();
        let columns = columns();
        let optional: Vec<&str> = params
            .iter()
            .filter(|p| p.default.is_some())
            .map(|p| p.column)
            .chain([MODEL_COLUMN])
            .collect();
        let table = crate::csv_table::read_optional(text, source, &columns, &optional)?;
        let header_line = table.header_line;
        let mut machines: Vec<MachineData> = Vec::new();
        let mut names = std::collections::HashSet::new();
        for (line, cells) in table.rows {
            let at = |name: &str| columns.iter().position(|c| *c == name).unwrap();
            let cell = |name: &str| cells[at(name)];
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
            // A declared parameter: its default when the table has no such column, else
            // the cell checked against its declaration (never replaced).
            let param = |p: &MachineParam| -> Result<f64, SimError> {
                match p.default {
                    Some(v) if table.absent[at(p.column)] => Ok(v),
                    _ => {
                        let x = num(p.column)?;
                        p.check(x)
                            .map_err(|reason| err(line, p.column, cell(p.column), reason))
                    }
                }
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
            let model = match table.absent[at(MODEL_COLUMN)] {
                true => None,
                false if cell(MODEL_COLUMN).is_empty() => None,
                false => Some(
                    crate::machine::MachineKind::parse(cell(MODEL_COLUMN))
                        .map_err(|reason| err(line, MODEL_COLUMN, cell(MODEL_COLUMN), reason))?,
                ),
            };
            let mut m = MachineData {
                name,
                bus,
                model,
                h: 0.0,
                d: 0.0,
                x_d: 0.0,
                x_d_prime: 0.0,
                x_q: 0.0,
                x_q_prime: 0.0,
                t_do_prime: 0.0,
                t_qo_prime: 0.0,
                devices: Vec::new(),
            };
            for p in &params {
                (p.set)(&mut m, param(p)?);
            }
            // The rules between parameters, of every registered model.
            check_all(&m).map_err(|(column, reason)| {
                let value = params
                    .iter()
                    .find(|p| p.column == column)
                    .map_or_else(String::new, |p| (p.get)(&m).to_string());
                let value = if table.absent[at(column)] {
                    value
                } else {
                    cell(column).to_string()
                };
                err(line, column, &value, reason)
            })?;
            let devices = match cell("exciter") {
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
                    Vec::new()
                }
                "type2" => vec![DeviceData::Type2(Type2Params {
                    k_a: plausible(
                        "KA",
                        "the regulator gain KA",
                        KA_RANGE.0,
                        KA_RANGE.1,
                        "pu/pu",
                    )?,
                    t_a: plausible("TA_s", "the time constant TA", TA_RANGE.0, TA_RANGE.1, "s")?,
                })],
                other => {
                    return Err(err(
                        line,
                        "exciter",
                        other,
                        "unknown exciter (expected `none` or `type2`)".into(),
                    ));
                }
            };
            m.devices = devices;
            machines.push(m);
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
                model: None,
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
        let params = table_params();
        let mut out = columns().join(",");
        out.push('\n');
        for m in &self.machines {
            let (ka, ta, exciter) = match m.devices.iter().find_map(DeviceData::type2) {
                None => (String::new(), String::new(), "none"),
                Some(p) => (p.k_a.to_string(), p.t_a.to_string(), "type2"),
            };
            let mut row = vec![m.name.clone(), m.bus.to_string()];
            row.extend(params.iter().map(|p| (p.get)(m).to_string()));
            row.extend([ka, ta, exciter.to_string()]);
            row.push(m.model.map_or("", |k| k.as_str()).to_string());
            out.push_str(&row.join(","));
            out.push('\n');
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
                    parameter: columns()
                        .into_iter()
                        .find(|c| *c == field)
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

    /// The optional `model` column chooses a machine's model (empty: the design's), a bad
    /// name is refused naming the models, and it survives a round trip through `to_csv`.
    #[test]
    fn the_model_column_chooses_a_machine_model_per_machine() {
        let head = HEADER.trim_end().to_string() + ",model\n";
        let row = |g: &str, model: &str| {
            format!("{g},{},5,0,1.0,0.3,0.9,0.3,6,0.5,,,none,{model}\n", &g[1..])
        };
        let t = MachineTable::from_csv_str(
            &format!("{head}{}{}", row("G1", "classical"), row("G2", "")),
            "m.csv",
        )
        .unwrap();
        assert_eq!(t.machines[0].model, Some(crate::MachineKind::Classical));
        assert_eq!(t.machines[1].model, None);
        let back = MachineTable::from_csv_str(&t.to_csv(), "m.csv").unwrap();
        assert_eq!(back.machines, t.machines);
        let e = MachineTable::from_csv_str(&format!("{head}{}", row("G1", "genrou")), "m.csv")
            .unwrap_err()
            .to_string();
        assert!(e.contains("m.csv:2: column `model` = \"genrou\""), "{e}");
        assert!(e.contains("two-axis"), "{e}");
        // Without the column every machine has the design's model.
        let t = MachineTable::from_csv_str(
            &format!(
                "{HEADER}{}",
                row("G1", "").trim_end().trim_end_matches(',').to_string() + "\n"
            ),
            "m.csv",
        )
        .unwrap();
        assert_eq!(t.machines[0].model, None);
    }

    /// The columns are the declarations: the shaft's and each registered model's, once
    /// each; a column with a default may be left out, a present cell is checked, a
    /// model's cross rule names its column.
    #[test]
    fn columns_come_from_the_model_declarations() {
        assert_eq!(
            columns(),
            [
                "gen", "bus", "H_s", "D", "xd_p", "xd", "Tdo_p_s", "xq", "xq_p", "Tqo_p_s", "KA",
                "TA_s", "exciter", "model"
            ]
        );
        for k in crate::MachineKind::ALL {
            for p in k.params() {
                assert!(columns().contains(&p.column), "{k}: {}", p.column);
            }
        }
        assert_eq!(
            crate::MachineKind::Classical
                .params()
                .iter()
                .map(|p| p.column)
                .collect::<Vec<_>>(),
            ["H_s", "D", "xd_p"]
        );
        // D and Tqo_p_s left out: their defaults (0, 0) for every machine.
        let text = "gen,bus,H_s,xd,xd_p,xq,xq_p,Tdo_p_s,KA,TA_s,exciter\n\
                    G1,39,500,0.02,0.006,0.019,0.008,7,,,none\n";
        let t = MachineTable::from_csv_str(text, "m.csv").unwrap();
        assert_eq!((t.machines[0].d, t.machines[0].t_qo_prime), (0.0, 0.0));
        assert_eq!((t.machines[0].h, t.machines[0].x_d_prime), (500.0, 0.006));
        // A column without a default may not be left out.
        let e = MachineTable::from_csv_str(
            "gen,bus,H_s,D,xd,xq,xq_p,Tdo_p_s,Tqo_p_s,KA,TA_s,exciter\n",
            "m.csv",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("xd_p") && e.contains("missing column"), "{e}");
        // An empty cell of a column with a default is an error, not the default.
        let e = MachineTable::from_csv_str(
            &format!("{HEADER}G1,39,5,,0.02,0.006,0.019,0.008,7,0.7,,,none\n"),
            "m.csv",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("m.csv") && e.contains("`D`"), "{e}");
        // A model's cross rule names the column and the value.
        let e = MachineTable::from_csv_str(
            &format!("{HEADER}G7,39,5,0,0.02,0.006,0.004,0.008,7,0.7,,,none\n"),
            "m.csv",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("`xq` = \"0.004\"") && e.contains("two-axis"),
            "{e}"
        );
    }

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
            t.machines[1].devices,
            [DeviceData::Type2(Type2Params {
                k_a: 6.2,
                t_a: 0.05
            })]
        );
        assert!(t.machines[0].devices.is_empty());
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
