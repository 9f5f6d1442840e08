//! The machine and exciter table (CSV).
//!
//! Format: lines starting with `#` are comments; the first other line is the header
//! `gen,bus,H_s,D,xd,xd_p,xq,xq_p,Tdo_p_s,Tqo_p_s,KA,TA_s,exciter` (columns in any order,
//! each exactly once, no others); then one row per machine. Units: impedances in pu on
//! the system base (100 MVA), H in s on that base, D in pu power per (rad/s), time
//! constants in s. `exciter` is `none` (constant field voltage; KA, TA empty) or
//! `type2` (first-order IEEE Type-II exciter TA·dEfd/dt = −Efd + KA·(Vref + Vc − Vt)).

use std::path::Path;

use crate::SimError;
use crate::device::{DeviceData, Type2Params};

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
    /// Device components ([`crate::device`]): at most one exciter (none: constant field
    /// voltage; the table's `exciter = type2` is a [`crate::device::type2`] device), one
    /// governor (none: constant Pm) and one stabilizer.
    pub devices: Vec<DeviceData>,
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
            if machines.iter().any(|m| m.name == name) {
                return Err(err(line, "gen", &name, "duplicate machine name".into()));
            }
            let bus_text = cell("bus");
            let bus: u32 = bus_text
                .parse()
                .map_err(|_| err(line, "bus", bus_text, "not a bus number".into()))?;
            if let Some(m) = machines.iter().find(|m| m.bus == bus) {
                return Err(err(
                    line,
                    "bus",
                    bus_text,
                    format!("machine {} is already at this bus", m.name),
                ));
            }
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
                devices,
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
            let (ka, ta, exciter) = match m.devices.iter().find_map(DeviceData::type2) {
                None => (String::new(), String::new(), "none"),
                Some(p) => (p.k_a.to_string(), p.t_a.to_string(), "type2"),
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
