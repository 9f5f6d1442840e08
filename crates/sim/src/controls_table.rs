//! The controls table (CSV): each generator's exciter and governor, amending a
//! [`MachineTable`] (the benchmark's standard controls of the IEEE 39-bus system,
//! `designs/ieee39/controls.csv`).
//!
//! Format, as the machine table's: lines starting with `#` are comments, a leading UTF-8
//! byte-order mark is skipped; the first other line is the header with the columns of
//! [`COLUMNS`] (in any order, each exactly once, no others); then one row per generator.
//! - `gen`, `bus`: the machine, by name and terminal bus, both as in the machine table;
//!   `Sn_MVA`: its rating [MVA] (the base of the `*_mach` columns);
//! - `exc_type`: `FO1` (the first-order IEEE Type-II exciter
//!   TA·dEfd/dt = −Efd + KA·(Vref + Vc − Vt) with FO_EFDMIN ≤ Efd ≤ FO_EFDMAX; columns
//!   `FO_KA`, `FO_TA`, `FO_EFDMAX`, `FO_EFDMIN`) or `DC1A` ([`crate::device::dc1a`];
//!   columns `DC_<parameter>`, and `DC_SAT_A`, `DC_SAT_B` = the saturation constants A, B,
//!   which must agree with those of (E1, SE1), (E2, SE2));
//! - `gov_type`: empty (constant Pm) or `TGOV1` ([`crate::device::tgov1`]; columns
//!   `GOV_<parameter>` on the 100 MVA system base, and `GOV_R_mach`, `GOV_VMAX_mach`,
//!   `GOV_VMIN_mach` on the machine base, which must agree:
//!   GOV_R = GOV_R_mach·100/Sn, GOV_VMAX = GOV_VMAX_mach·Sn/100, likewise VMIN);
//! - the cells of a control a row does not have are empty, every other cell is a number.
//!
//! Every error is a [`SimError::MachineTable`] naming the file, the line, the column and
//! the value (device parameters are checked by the devices' own `validate`, their
//! message kept), except a table that cannot be read or that leaves a machine without
//! a row ([`SimError::MachineMatch`], naming the file).

use std::path::Path;

use crate::SimError;
use crate::device::Type2Params;
use crate::device::dc1a::Dc1aParams;
use crate::device::tgov1::Tgov1Params;
use crate::device::{DeviceData, Role};
use crate::machine_table::MachineTable;

/// The columns of a controls table.
pub const COLUMNS: [&str; 36] = [
    "gen",
    "bus",
    "Sn_MVA",
    "exc_type",
    "gov_type",
    "FO_KA",
    "FO_TA",
    "FO_EFDMAX",
    "FO_EFDMIN",
    "DC_TR",
    "DC_KA",
    "DC_TA",
    "DC_TB",
    "DC_TC",
    "DC_KE",
    "DC_TE",
    "DC_KF",
    "DC_TF",
    "DC_VRMAX",
    "DC_VRMIN",
    "DC_E1",
    "DC_SE1",
    "DC_E2",
    "DC_SE2",
    "DC_SAT_A",
    "DC_SAT_B",
    "GOV_R_mach",
    "GOV_R",
    "GOV_VMAX_mach",
    "GOV_VMAX",
    "GOV_VMIN_mach",
    "GOV_VMIN",
    "GOV_T1",
    "GOV_T2",
    "GOV_T3",
    "GOV_Dt",
];

/// Relative tolerance of the cross-checks (saturation constants, base conversions).
pub const REL_TOL: f64 = 1e-9;

/// A unit's exciter in the controls table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ExciterControl {
    /// First-order IEEE Type-II exciter (the FBL design's): gain KA [pu/pu], time constant
    /// TA [s], field limits [pu].
    Fo1 {
        k_a: f64,
        t_a: f64,
        efd_min: f64,
        efd_max: f64,
    },
    /// DC1A exciter (a device).
    Dc1a(Dc1aParams),
}

/// A unit's governor in the controls table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GovernorControl {
    /// None: constant mechanical power.
    None,
    /// TGOV1 governor (a device), on the 100 MVA system base.
    Tgov1(Tgov1Params),
}

/// One generator's controls.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlsRow {
    /// Machine name, e.g. `G9`.
    pub name: String,
    /// Terminal bus (external bus number).
    pub bus: u32,
    /// Machine rating Sn [MVA] (the base of the `*_mach` columns).
    pub s_n_mva: f64,
    /// Exciter.
    pub exciter: ExciterControl,
    /// Governor.
    pub governor: GovernorControl,
    /// Line of the row in the file (1-based, for messages).
    pub line: usize,
}

/// A controls table: rows in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlsTable {
    /// Where the table came from (for messages).
    pub source: String,
    /// The rows.
    pub rows: Vec<ControlsRow>,
}

use crate::csv_table::table_err;

/// `x` rounded to 12 significant digits, in its shortest form (for messages).
fn sig12(x: f64) -> f64 {
    format!("{x:.11e}").parse().unwrap_or(x)
}

/// |x − y| ≤ [`REL_TOL`]·max(|x|, |y|, scale): relative, with `scale` the magnitude a
/// value near 0 is judged against.
fn agree(x: f64, y: f64, scale: f64) -> bool {
    (x - y).abs() <= REL_TOL * x.abs().max(y.abs()).max(scale)
}

impl ControlsTable {
    /// Read a controls table file.
    pub fn read(path: &Path) -> Result<Self, SimError> {
        let text = crate::csv_table::read_file(path, "the controls table")?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parse a controls table; `source` names it in error messages.
    pub fn parse(text: &str, source: &str) -> Result<Self, SimError> {
        let err = |line: usize, field: &str, value: &str, reason: String| {
            table_err(source, line, field, value, reason)
        };
        let table = crate::csv_table::read(text, source, &COLUMNS)?;
        let header_line = table.header_line;
        let mut rows: Vec<ControlsRow> = Vec::new();
        for (line, cells) in table.rows {
            let row = Row {
                source,
                line,
                cells: &cells,
            };
            let parsed = row.parse()?;
            if let Some(r) = rows.iter().find(|r| r.name == parsed.name) {
                return Err(err(
                    line,
                    "gen",
                    &parsed.name,
                    format!("duplicate machine name (also line {})", r.line),
                ));
            }
            // Several rows may name one bus (a bus with several machines); each row is
            // matched by its name and checked against that machine's bus.
            rows.push(parsed);
        }
        if rows.is_empty() {
            return Err(err(
                header_line,
                "rows",
                "",
                "the table has a header but no generator".into(),
            ));
        }
        Ok(ControlsTable {
            source: source.to_string(),
            rows,
        })
    }

    /// Amend `machines` with the table: FO1 → a [`crate::device::type2`] device (its FO_EFDMIN,
    /// FO_EFDMAX must equal the system's `efd_limits` (min, max) [pu]); DC1A → no
    /// first-order exciter and a [`DeviceData::Dc1a`]; TGOV1 → a [`DeviceData::Tgov1`].
    /// Every row must name a machine of the table at its bus, and every machine must
    /// have a row. On error `machines` is unchanged.
    pub fn apply(
        &self,
        machines: &mut MachineTable,
        efd_limits: (f64, f64),
    ) -> Result<(), SimError> {
        let src = self.source.as_str();
        let mut out = machines.machines.clone();
        let mut seen = vec![false; out.len()];
        for row in &self.rows {
            let line = row.line;
            let Some(k) = machines.index_of(&row.name) else {
                let known: Vec<String> = machines
                    .machines
                    .iter()
                    .map(|m| format!("{} (bus {})", m.name, m.bus))
                    .collect();
                return Err(table_err(
                    src,
                    line,
                    "gen",
                    &row.name,
                    format!(
                        "no machine {} in the machine table {} (it has {})",
                        row.name,
                        machines.source,
                        known.join(", ")
                    ),
                ));
            };
            let m = &mut out[k];
            if m.bus != row.bus {
                return Err(table_err(
                    src,
                    line,
                    "bus",
                    &row.bus.to_string(),
                    format!(
                        "machine {} is at bus {} in the machine table {}, this row puts it at bus {}",
                        row.name, m.bus, machines.source, row.bus
                    ),
                ));
            }
            seen[k] = true;
            // A machine has at most one exciter (the first-order one or a device) and one
            // governor.
            let taken = |devices: &[DeviceData], role: Role, field: &str, value: &str| match devices
                .iter()
                .find(|d| d.role() == role)
            {
                Some(other) => Err(table_err(
                    src,
                    line,
                    field,
                    value,
                    format!(
                        "machine {} already has a {} {}",
                        row.name,
                        other.name(),
                        role.as_str()
                    ),
                )),
                None => Ok(()),
            };
            // The row's exciter replaces the machine table's first-order one (`exciter =
            // type2`, a TYPE2 device); any other exciter already there is refused.
            m.devices
                .retain(|d| !(d.role() == Role::Exciter && d.first_order_field()));
            match row.exciter {
                ExciterControl::Fo1 {
                    k_a,
                    t_a,
                    efd_min,
                    efd_max,
                } => {
                    let (lo, hi) = efd_limits;
                    for (field, v, sys) in [("FO_EFDMIN", efd_min, lo), ("FO_EFDMAX", efd_max, hi)]
                    {
                        if v != sys {
                            return Err(table_err(
                                src,
                                line,
                                field,
                                &v.to_string(),
                                format!(
                                    "the FO1 field limits [{efd_min}, {efd_max}] pu of machine {} must equal \
                                     the system's field-voltage limits (efd_limits) [{lo}, {hi}] pu: \
                                     every first-order exciter has those",
                                    row.name
                                ),
                            ));
                        }
                    }
                    taken(&m.devices, Role::Exciter, "exc_type", "FO1")?;
                    m.devices.push(DeviceData::Type2(Type2Params { k_a, t_a }));
                }
                ExciterControl::Dc1a(p) => {
                    taken(&m.devices, Role::Exciter, "exc_type", "DC1A")?;
                    m.devices.push(DeviceData::Dc1a(p));
                }
            }
            if let GovernorControl::Tgov1(p) = row.governor {
                taken(&m.devices, Role::Governor, "gov_type", "TGOV1")?;
                m.devices.push(DeviceData::Tgov1(p));
            }
        }
        if let Some(k) = seen.iter().position(|s| !s) {
            let m = &machines.machines[k];
            return Err(SimError::MachineMatch {
                file: src.to_string(),
                reason: format!(
                    "no row for machine {} (bus {}) of the machine table {}: every machine needs its controls",
                    m.name, m.bus, machines.source
                ),
            });
        }
        machines.machines = out;
        Ok(())
    }
}

/// One data row being parsed.
struct Row<'a> {
    source: &'a str,
    line: usize,
    /// Fields in [`COLUMNS`] order.
    cells: &'a [&'a str],
}

impl Row<'_> {
    fn cell(&self, name: &str) -> &str {
        let c = COLUMNS
            .iter()
            .position(|c| *c == name)
            .expect("a known column");
        self.cells[c]
    }

    fn err(&self, field: &str, reason: String) -> SimError {
        table_err(self.source, self.line, field, self.cell(field), reason)
    }

    /// A finite number; `why` says why the cell is required (for an empty one).
    fn num(&self, name: &str, why: &str) -> Result<f64, SimError> {
        let v = self.cell(name);
        if v.is_empty() {
            return Err(self.err(name, format!("empty cell: a number is required ({why})")));
        }
        let x: f64 = v
            .parse()
            .map_err(|_| self.err(name, "not a number".into()))?;
        if !x.is_finite() {
            return Err(self.err(name, "not a finite number".into()));
        }
        Ok(x)
    }

    /// The cells of `prefix` must be empty (`why`: the row has no such control).
    fn empty(&self, prefix: &str, why: &str) -> Result<(), SimError> {
        match COLUMNS
            .iter()
            .find(|c| c.starts_with(prefix) && !self.cell(c).is_empty())
        {
            Some(c) => Err(self.err(c, format!("must be empty ({why})"))),
            None => Ok(()),
        }
    }

    /// A device's parameter error as a table error at the parameter's column
    /// `<prefix><parameter>`, the device's message kept.
    fn device_err(&self, prefix: &str, e: SimError) -> SimError {
        let column = match &e {
            SimError::DeviceParameter { parameter, .. } => {
                let c = format!("{prefix}{parameter}");
                COLUMNS.iter().find(|k| **k == c).copied()
            }
            _ => None,
        };
        match column {
            Some(c) => self.err(c, e.to_string()),
            None => table_err(self.source, self.line, "row", "", e.to_string()),
        }
    }

    fn parse(&self) -> Result<ControlsRow, SimError> {
        let name = self.cell("gen").to_string();
        if name.is_empty() {
            return Err(self.err("gen", "empty machine name".into()));
        }
        let bus: u32 = self
            .cell("bus")
            .parse()
            .map_err(|_| self.err("bus", "not a bus number".into()))?;
        let s_n = self.num("Sn_MVA", "the machine rating")?;
        if s_n <= 0.0 {
            return Err(self.err("Sn_MVA", "the machine rating Sn must be > 0 MVA".into()));
        }
        let exciter = match self.cell("exc_type") {
            "FO1" => {
                self.empty("DC_", "exc_type = FO1 has no DC1A parameters")?;
                let why = "exc_type = FO1";
                let k_a = self.num("FO_KA", why)?;
                let t_a = self.num("FO_TA", why)?;
                let efd_max = self.num("FO_EFDMAX", why)?;
                let efd_min = self.num("FO_EFDMIN", why)?;
                use crate::machine_table::{KA_RANGE, TA_RANGE};
                if !(KA_RANGE.0..=KA_RANGE.1).contains(&k_a) {
                    return Err(self.err(
                        "FO_KA",
                        format!(
                            "the regulator gain KA must be within [{:e}, {:e}] pu/pu",
                            KA_RANGE.0, KA_RANGE.1
                        ),
                    ));
                }
                if !(TA_RANGE.0..=TA_RANGE.1).contains(&t_a) {
                    return Err(self.err(
                        "FO_TA",
                        format!(
                            "the time constant TA must be within [{:e}, {:e}] s",
                            TA_RANGE.0, TA_RANGE.1
                        ),
                    ));
                }
                if efd_min >= efd_max {
                    return Err(self.err("FO_EFDMIN", format!("must be < FO_EFDMAX = {efd_max}")));
                }
                ExciterControl::Fo1 {
                    k_a,
                    t_a,
                    efd_min,
                    efd_max,
                }
            }
            "DC1A" => {
                self.empty("FO_", "exc_type = DC1A has no first-order exciter")?;
                let n = |c: &str| self.num(c, "exc_type = DC1A");
                let p = Dc1aParams {
                    t_r: n("DC_TR")?,
                    k_a: n("DC_KA")?,
                    t_a: n("DC_TA")?,
                    t_b: n("DC_TB")?,
                    t_c: n("DC_TC")?,
                    k_e: n("DC_KE")?,
                    t_e: n("DC_TE")?,
                    k_f: n("DC_KF")?,
                    t_f: n("DC_TF")?,
                    vr_min: n("DC_VRMIN")?,
                    vr_max: n("DC_VRMAX")?,
                    e1: n("DC_E1")?,
                    se1: n("DC_SE1")?,
                    e2: n("DC_E2")?,
                    se2: n("DC_SE2")?,
                };
                let (sat_a, sat_b) = (n("DC_SAT_A")?, n("DC_SAT_B")?);
                let sat = p.validate(&name).map_err(|e| self.device_err("DC_", e))?;
                let r = crate::error::readable_value;
                let points = format!(
                    "(E1, SE1, E2, SE2) = ({}, {}, {}, {})",
                    r(p.e1),
                    r(p.se1),
                    r(p.e2),
                    r(p.se2)
                );
                // A is a field voltage of the order of E1, E2: judged against them near 0.
                if !agree(sat_a, sat.a, p.e1.abs().max(p.e2.abs())) {
                    return Err(self.err(
                        "DC_SAT_A",
                        format!(
                            "disagrees with the saturation constant A = {} of {points} \
                             (relative tolerance {REL_TOL:e})",
                            sig12(sat.a)
                        ),
                    ));
                }
                if !agree(sat_b, sat.b, 0.0) {
                    return Err(self.err(
                        "DC_SAT_B",
                        format!(
                            "disagrees with the saturation constant B = {} of {points} \
                             (relative tolerance {REL_TOL:e})",
                            sig12(sat.b)
                        ),
                    ));
                }
                ExciterControl::Dc1a(p)
            }
            other => {
                return Err(self.err(
                    "exc_type",
                    format!("unknown exciter type {other:?} (expected FO1 or DC1A)"),
                ));
            }
        };
        let governor = match self.cell("gov_type") {
            "" => {
                self.empty("GOV_", "no governor: gov_type is empty")?;
                GovernorControl::None
            }
            "TGOV1" => {
                let n = |c: &str| self.num(c, "gov_type = TGOV1");
                let p = Tgov1Params {
                    r: n("GOV_R")?,
                    t1: n("GOV_T1")?,
                    t2: n("GOV_T2")?,
                    t3: n("GOV_T3")?,
                    dt: n("GOV_Dt")?,
                    v_min: n("GOV_VMIN")?,
                    v_max: n("GOV_VMAX")?,
                };
                p.validate(&name).map_err(|e| self.device_err("GOV_", e))?;
                let checks = [
                    ("GOV_R", p.r, "GOV_R_mach", "·100/Sn_MVA", 100.0 / s_n),
                    (
                        "GOV_VMAX",
                        p.v_max,
                        "GOV_VMAX_mach",
                        "·Sn_MVA/100",
                        s_n / 100.0,
                    ),
                    (
                        "GOV_VMIN",
                        p.v_min,
                        "GOV_VMIN_mach",
                        "·Sn_MVA/100",
                        s_n / 100.0,
                    ),
                ];
                for (field, v, mach, op, factor) in checks {
                    let m = n(mach)?;
                    let expected = m * factor;
                    if !agree(v, expected, 0.0) {
                        return Err(self.err(
                            field,
                            format!(
                                "disagrees with {mach}{op} = {}{} = {} on the 100 MVA base \
                                 (relative tolerance {REL_TOL:e})",
                                crate::error::readable_value(m),
                                op.replace("Sn_MVA", &crate::error::readable_value(s_n)),
                                sig12(expected)
                            ),
                        ));
                    }
                }
                GovernorControl::Tgov1(p)
            }
            other => {
                return Err(self.err(
                    "gov_type",
                    format!("unknown governor type {other:?} (expected TGOV1, or empty for none)"),
                ));
            }
        };
        Ok(ControlsRow {
            name,
            bus,
            s_n_mva: s_n,
            exciter,
            governor,
            line: self.line,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shipped_path() -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../designs/ieee39/controls.csv")
    }

    fn shipped() -> String {
        std::fs::read_to_string(shipped_path()).unwrap()
    }

    fn machines() -> MachineTable {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../designs/ieee39/machines.csv");
        MachineTable::from_csv_file(&p).unwrap()
    }

    /// 1-based line of the row of `gen` in `text`.
    fn line_of(text: &str, gen_name: &str) -> usize {
        text.lines()
            .position(|l| l.starts_with(&format!("{gen_name},")))
            .unwrap()
            + 1
    }

    /// The shipped table with the cell (`gen_name`, `column`) set to `value`.
    fn edit(gen_name: &str, column: &str, value: &str) -> String {
        let text = shipped();
        let header = text.lines().find(|l| l.starts_with("gen,")).unwrap();
        let c = header.split(',').position(|h| h == column).unwrap();
        text.lines()
            .map(|l| {
                if l.starts_with(&format!("{gen_name},")) {
                    let mut cells: Vec<&str> = l.split(',').collect();
                    cells[c] = value;
                    cells.join(",")
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n")
    }

    /// The refusal of `text`: (line, column, value, message).
    fn refusal(text: &str) -> (usize, String, String, String) {
        let e = ControlsTable::parse(text, "c.csv").unwrap_err();
        match &e {
            SimError::MachineTable {
                line, field, value, ..
            } => (*line, field.clone(), value.clone(), e.to_string()),
            other => panic!("unexpected error {other}"),
        }
    }

    #[test]
    fn parses_the_shipped_table() {
        let t = ControlsTable::read(&shipped_path()).unwrap();
        assert_eq!(t.rows.len(), 10);
        let names: Vec<&str> = t.rows.iter().map(|r| r.name.as_str()).collect();
        assert_eq!(
            names,
            ["G1", "G2", "G3", "G4", "G5", "G6", "G7", "G8", "G9", "G10"]
        );
        for r in &t.rows[2..4] {
            assert_eq!(
                r.exciter,
                ExciterControl::Fo1 {
                    k_a: 5.0,
                    t_a: 0.06,
                    efd_min: -5.0,
                    efd_max: 5.0
                },
                "{}",
                r.name
            );
            assert_eq!(r.governor, GovernorControl::None, "{}", r.name);
        }
        let g9 = &t.rows[8];
        assert_eq!((g9.bus, g9.s_n_mva), (38, 1684.1));
        let ExciterControl::Dc1a(dc) = g9.exciter else {
            panic!("G9 has a DC1A")
        };
        assert_eq!((dc.k_a, dc.t_a, dc.k_e, dc.t_e), (40.0, 0.02, 1.0, 0.95));
        assert_eq!(
            (dc.k_f, dc.t_f, dc.vr_min, dc.vr_max),
            (0.23, 1.3, -9.9, 9.9)
        );
        let GovernorControl::Tgov1(gov) = g9.governor else {
            panic!("G9 has a TGOV1")
        };
        let r = 0.05 * 100.0 / 1684.1;
        assert!((gov.r - r).abs() <= REL_TOL * r, "R = {}", gov.r);
        assert_eq!((gov.v_max, gov.v_min), (17.68305, 1.6841));
        assert_eq!((gov.t1, gov.t2, gov.t3, gov.dt), (0.05, 1.0, 2.1, 0.0));
        for r in t.rows.iter().filter(|r| r.name != "G3" && r.name != "G4") {
            assert!(matches!(r.exciter, ExciterControl::Dc1a(_)), "{}", r.name);
            assert!(
                matches!(r.governor, GovernorControl::Tgov1(_)),
                "{}",
                r.name
            );
        }
    }

    #[test]
    fn skips_a_byte_order_mark() {
        let t = ControlsTable::parse(&format!("\u{feff}{}", shipped()), "c.csv").unwrap();
        assert_eq!(t.rows.len(), 10);
    }

    #[test]
    fn applies_to_the_machine_table() {
        let t = ControlsTable::read(&shipped_path()).unwrap();
        let mut m = machines();
        t.apply(&mut m, (-5.0, 5.0)).unwrap();
        for g in &m.machines {
            if g.name == "G3" || g.name == "G4" {
                assert_eq!(
                    g.devices,
                    [DeviceData::Type2(Type2Params {
                        k_a: 5.0,
                        t_a: 0.06
                    })]
                );
            } else {
                let names: Vec<&str> = g.devices.iter().map(DeviceData::name).collect();
                assert_eq!(names, ["DC1A", "TGOV1"], "{}", g.name);
            }
        }
        // Applying twice: every machine already has its devices.
        let e = t.apply(&mut m, (-5.0, 5.0)).unwrap_err().to_string();
        assert!(e.contains("machine G1 already has a DC1A exciter"), "{e}");
    }

    /// Values positive but outside any device's range are refused with their column
    /// (FO1) or their parameter (the devices' declared units): they failed late, as an
    /// equilibrium residual of 4e284.
    #[test]
    fn refuses_implausible_values() {
        let (_, field, value, e) = refusal(&edit("G3", "FO_TA", "1e-300"));
        assert_eq!((field.as_str(), value.as_str()), ("FO_TA", "1e-300"));
        assert!(e.contains("within [1e-4, 1e3] s"), "{e}");
        for (column, value, needle) in [
            (
                "DC_TA",
                "1e-300",
                "a time constant must be 0 or within [1e-4, 1e4] s",
            ),
            (
                "GOV_T1",
                "1e-300",
                "a time constant must be 0 or within [1e-4, 1e4] s",
            ),
            ("DC_KA", "1e12", "a gain must be at most 1e6"),
        ] {
            let (_, field, v, e) = refusal(&edit("G1", column, value));
            assert_eq!((field.as_str(), v.as_str()), (column, value));
            assert!(
                e.contains("machine G1") && e.contains(needle),
                "{column}: {e}"
            );
        }
    }

    #[test]
    fn refuses_bad_headers() {
        let text = shipped();
        let h = line_of(&text, "gen");
        let (line, field, _, e) = refusal(&text.replace(",GOV_Dt\n", ",GOV_DT\n"));
        assert_eq!((line, field.as_str()), (h, "GOV_DT"));
        assert!(
            e.contains("unknown column (expected gen,bus,Sn_MVA,"),
            "{e}"
        );
        let (_, field, _, e) = refusal(&text.replace(",GOV_Dt\n", ",GOV_T3\n"));
        assert_eq!(field, "GOV_T3");
        assert!(e.contains("column appears twice"), "{e}");
        let (_, field, _, e) = refusal(&text.replace(",GOV_Dt\n", "\n"));
        assert_eq!(field, "GOV_Dt");
        assert!(e.contains("missing column in the header"), "{e}");
        let (_, _, _, e) = refusal("# nothing\n");
        assert!(e.contains("the table is empty"), "{e}");
    }

    #[test]
    fn refuses_unknown_types_naming_the_accepted() {
        let text = edit("G5", "exc_type", "ST1A");
        let (line, field, value, e) = refusal(&text);
        assert_eq!(
            (line, field.as_str(), value.as_str()),
            (line_of(&text, "G5"), "exc_type", "ST1A")
        );
        assert!(
            e.starts_with(&format!("c.csv:{line}: column `exc_type` = \"ST1A\"")),
            "{e}"
        );
        assert!(
            e.contains("unknown exciter type \"ST1A\" (expected FO1 or DC1A)"),
            "{e}"
        );
        let (_, field, value, e) = refusal(&edit("G5", "gov_type", "IEEEG1"));
        assert_eq!((field.as_str(), value.as_str()), ("gov_type", "IEEEG1"));
        assert!(
            e.contains("unknown governor type \"IEEEG1\" (expected TGOV1, or empty for none)"),
            "{e}"
        );
    }

    #[test]
    fn refuses_cells_of_controls_a_unit_does_not_have() {
        let (_, field, value, e) = refusal(&edit("G3", "DC_KA", "10"));
        assert_eq!((field.as_str(), value.as_str()), ("DC_KA", "10"));
        assert!(
            e.contains("must be empty (exc_type = FO1 has no DC1A parameters)"),
            "{e}"
        );
        let (_, field, _, e) = refusal(&edit("G5", "FO_KA", "5"));
        assert_eq!(field, "FO_KA");
        assert!(
            e.contains("must be empty (exc_type = DC1A has no first-order exciter)"),
            "{e}"
        );
        let (_, field, _, e) = refusal(&edit("G3", "GOV_T1", "0.5"));
        assert_eq!(field, "GOV_T1");
        assert!(
            e.contains("must be empty (no governor: gov_type is empty)"),
            "{e}"
        );
    }

    #[test]
    fn refuses_empty_and_non_numeric_cells() {
        let (_, field, value, e) = refusal(&edit("G9", "DC_TE", ""));
        assert_eq!((field.as_str(), value.as_str()), ("DC_TE", ""));
        assert!(
            e.contains("empty cell: a number is required (exc_type = DC1A)"),
            "{e}"
        );
        let (_, field, _, e) = refusal(&edit("G9", "GOV_T3", ""));
        assert_eq!(field, "GOV_T3");
        assert!(
            e.contains("empty cell: a number is required (gov_type = TGOV1)"),
            "{e}"
        );
        let (_, field, value, e) = refusal(&edit("G3", "FO_TA", "fast"));
        assert_eq!((field.as_str(), value.as_str()), ("FO_TA", "fast"));
        assert!(e.contains("not a number"), "{e}");
        let (_, field, _, e) = refusal(&edit("G3", "FO_EFDMIN", "6"));
        assert_eq!(field, "FO_EFDMIN");
        assert!(e.contains("must be < FO_EFDMAX = 5"), "{e}");
        let (_, field, _, e) = refusal(&edit("G3", "Sn_MVA", "0"));
        assert_eq!(field, "Sn_MVA");
        assert!(e.contains("the machine rating Sn must be > 0 MVA"), "{e}");
    }

    #[test]
    fn refuses_bad_rows() {
        let text = shipped().replace("G10,30,", "G9,30,");
        let (line, field, _, e) = refusal(&text);
        assert_eq!((line, field.as_str()), (line_of(&text, "G9") + 1, "gen"));
        assert!(
            e.contains(&format!(
                "duplicate machine name (also line {})",
                line_of(&text, "G9")
            )),
            "{e}"
        );
        // Two rows at one bus parse (a bus may hold several machines); each is checked
        // against its own machine's bus when the table is applied.
        ControlsTable::parse(&shipped().replace("G10,30,", "G10,38,"), "c.csv").unwrap();
        let (_, field, _, e) = refusal(&shipped().replace("G10,30,", "G10,30,1,"));
        assert_eq!(field, "row");
        assert!(e.contains("37 fields, the header has 36"), "{e}");
    }

    #[test]
    fn refuses_saturation_constants_that_disagree_with_the_points() {
        let text = edit("G9", "DC_SAT_A", "2.8057");
        let (line, field, value, e) = refusal(&text);
        assert_eq!(
            (line, field.as_str(), value.as_str()),
            (line_of(&text, "G9"), "DC_SAT_A", "2.8057")
        );
        assert!(
            e.contains("column `DC_SAT_A` = \"2.8057\": disagrees with the saturation constant A = 2.80568801588 of"),
            "{e}"
        );
        assert!(
            e.contains("of (E1, SE1, E2, SE2) = (3, 0.03, 4, 0.85) (relative tolerance 1e-9)"),
            "{e}"
        );
        let (_, field, _, e) = refusal(&edit("G9", "DC_SAT_B", "2.3837"));
        assert_eq!(field, "DC_SAT_B");
        assert!(
            e.contains("disagrees with the saturation constant B = 2.38365466512 of"),
            "{e}"
        );
        // Within the tolerance: accepted (G2's A is 0 up to rounding).
        ControlsTable::parse(&edit("G9", "DC_SAT_A", "2.805688015880001"), "c.csv").unwrap();
    }

    #[test]
    fn refuses_governor_values_that_disagree_with_the_machine_base() {
        let (_, field, value, e) = refusal(&edit("G9", "GOV_R", "0.003"));
        assert_eq!((field.as_str(), value.as_str()), ("GOV_R", "0.003"));
        assert!(
            e.contains(
                "disagrees with GOV_R_mach·100/Sn_MVA = 0.05·100/1684.1 = 0.002968944837 on"
            ),
            "{e}"
        );
        assert!(
            e.contains("on the 100 MVA base (relative tolerance 1e-9)"),
            "{e}"
        );
        let (_, field, _, e) = refusal(&edit("G9", "GOV_VMAX", "17.7"));
        assert_eq!(field, "GOV_VMAX");
        assert!(
            e.contains("disagrees with GOV_VMAX_mach·Sn_MVA/100 = 1.05·1684.1/100 = 17.68305 on"),
            "{e}"
        );
        let (_, field, _, e) = refusal(&edit("G9", "GOV_VMIN", "1.6"));
        assert_eq!(field, "GOV_VMIN");
        assert!(
            e.contains("disagrees with GOV_VMIN_mach·Sn_MVA/100 = 0.1·1684.1/100 = 1.6841 on"),
            "{e}"
        );
    }

    #[test]
    fn refuses_device_parameters_by_the_devices_rules() {
        let (_, field, value, e) = refusal(&edit("G9", "DC_KA", "-40"));
        assert_eq!((field.as_str(), value.as_str()), ("DC_KA", "-40"));
        assert!(
            e.contains(
                "machine G9: DC1A parameter `KA` = -40: must be a finite number > 0 [pu/pu]"
            ),
            "{e}"
        );
        let (_, field, _, e) = refusal(&edit("G9", "DC_VRMIN", "10"));
        assert_eq!(field, "DC_VRMIN");
        assert!(
            e.contains("DC1A parameter `VRMIN` = 10: must be < VRMAX = 9.9"),
            "{e}"
        );
        let (_, field, _, e) = refusal(&edit("G9", "GOV_T1", "0"));
        assert_eq!(field, "GOV_T1");
        assert!(
            e.contains("machine G9: TGOV1 parameter `T1` = 0: must be a finite number > 0 [s]"),
            "{e}"
        );
    }

    #[test]
    fn apply_refuses_rows_that_do_not_match_the_machines() {
        let t = ControlsTable::parse(&shipped().replace("G10,30,", "G11,30,"), "c.csv").unwrap();
        let mut m = machines();
        let before = m.clone();
        let e = t.apply(&mut m, (-5.0, 5.0)).unwrap_err().to_string();
        assert!(
            e.contains("column `gen` = \"G11\": no machine G11 in the machine table"),
            "{e}"
        );
        assert!(e.contains("G10 (bus 30)"), "{e}");
        assert_eq!(m, before, "unchanged on error");

        let t = ControlsTable::parse(&shipped().replace("G10,30,", "G10,29,"), "c.csv").unwrap();
        let e = t.apply(&mut m, (-5.0, 5.0)).unwrap_err().to_string();
        assert!(
            e.contains("column `bus` = \"29\": machine G10 is at bus 30 in the machine table"),
            "{e}"
        );
        assert!(e.contains("this row puts it at bus 29"), "{e}");

        let text: String = shipped()
            .lines()
            .filter(|l| !l.starts_with("G7,"))
            .map(|l| format!("{l}\n"))
            .collect();
        let t = ControlsTable::parse(&text, "c.csv").unwrap();
        let e = t.apply(&mut m, (-5.0, 5.0)).unwrap_err().to_string();
        assert!(
            e.starts_with("c.csv: no row for machine G7 (bus 36) of the machine table"),
            "{e}"
        );
        assert!(e.ends_with("every machine needs its controls"), "{e}");
    }

    #[test]
    fn apply_refuses_first_order_limits_other_than_the_systems() {
        let t = ControlsTable::read(&shipped_path()).unwrap();
        let mut m = machines();
        let e = t.apply(&mut m, (-6.0, 6.0)).unwrap_err().to_string();
        assert!(e.contains("column `FO_EFDMIN` = \"-5\""), "{e}");
        assert!(
            e.contains(
                "the FO1 field limits [-5, 5] pu of machine G3 must equal the system's \
                 field-voltage limits (efd_limits) [-6, 6] pu"
            ),
            "{e}"
        );
    }
}
