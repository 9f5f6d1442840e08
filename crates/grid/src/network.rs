//! Data model: buses, branches, generators and the network that holds them.
//!
//! Units follow MATPOWER: powers in MW / MVAr, impedances and admittances in per unit on
//! the system base `base_mva`, voltages in pu, angles in degrees. Bus numbers are external
//! ids; they are mapped to dense indices (the order of `Network::buses`) once, when the
//! network is built.

use std::collections::HashMap;
use std::path::Path;

use num_complex::Complex64;

use crate::GridError;

/// Bus type (MATPOWER column BUS_TYPE: 1 = PQ, 2 = PV, 3 = slack/reference).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BusType {
    /// Load bus: P and Q injections given.
    Pq,
    /// Voltage-controlled bus: P injection and |V| given.
    Pv,
    /// Reference bus: |V| and angle given.
    Slack,
}

/// A bus (one row of `mpc.bus`, or of a PSS/E RAW's bus data with its loads and shunts).
///
/// The load at the bus is ZIP: `S_load(V) = (pd + j qd) + (pi + j qi)·|V| + (gs − j bs)·|V|²`
/// (MW, MVAr; constant power, constant current, constant admittance).
#[derive(Debug, Clone, PartialEq)]
pub struct Bus {
    /// External bus number (BUS_I).
    pub id: u32,
    /// Bus type in the file (BUS_TYPE).
    pub kind: BusType,
    /// Active load, MW (PD).
    pub pd: f64,
    /// Reactive load, MVAr (QD).
    pub qd: f64,
    /// Constant-current active load, MW consumed at |V| = 1 pu: `P = pi·|V|` (PSS/E IP;
    /// MATPOWER has none: 0).
    pub pi: f64,
    /// Constant-current reactive load, MVAr consumed at |V| = 1 pu: `Q = qi·|V|` (PSS/E
    /// IQ; MATPOWER: 0).
    pub qi: f64,
    /// Shunt conductance: MW consumed at V = 1 pu (GS).
    pub gs: f64,
    /// Shunt susceptance: MVAr injected at V = 1 pu (BS).
    pub bs: f64,
    /// Voltage magnitude, pu (VM): the starting point, or a stored solution.
    pub vm: f64,
    /// Voltage angle, degrees (VA).
    pub va_deg: f64,
    /// Base voltage, kV (BASE_KV); informative only.
    pub base_kv: f64,
}

/// A branch (one row of `mpc.branch`): a line or a transformer in MATPOWER's π model with
/// an ideal transformer of complex ratio `t = ratio·e^{j·angle}` at the *from* end.
#[derive(Debug, Clone, PartialEq)]
pub struct Branch {
    /// From bus number (F_BUS): the tap side.
    pub from: u32,
    /// To bus number (T_BUS).
    pub to: u32,
    /// Series resistance, pu (BR_R).
    pub r: f64,
    /// Series reactance, pu (BR_X).
    pub x: f64,
    /// Total line charging susceptance, pu (BR_B), half at each end.
    pub b: f64,
    /// Off-nominal tap ratio (TAP); 0 in the file is stored as 1.0.
    pub ratio: f64,
    /// Phase shift, degrees (SHIFT): `V_from / V_internal = ratio·e^{j·angle}`.
    pub angle_deg: f64,
    /// Status (BR_STATUS = 1).
    pub in_service: bool,
}

/// A generator (one row of `mpc.gen`).
#[derive(Debug, Clone, PartialEq)]
pub struct Generator {
    /// Bus number (GEN_BUS).
    pub bus: u32,
    /// Active output, MW (PG).
    pub pg: f64,
    /// Reactive output, MVAr (QG).
    pub qg: f64,
    /// Voltage set-point, pu (VG), used on PV and slack buses.
    pub vg: f64,
    /// Status (GEN_STATUS = 1).
    pub in_service: bool,
    /// The machine's own MVA base [MVA] (MATPOWER MBASE, gen column 7; PSS/E MBASE); 0
    /// when the case gives none (MATPOWER then means the system base `baseMVA`). Read
    /// by the dynamic models only (machine data on its own base), never by the power flow.
    pub mbase: f64,
}

/// Where each row came from: the source name and the line of each row (0 = unknown).
#[derive(Debug, Clone, PartialEq, Default)]
pub(crate) struct SourceLines {
    pub(crate) file: String,
    pub(crate) base_mva: usize,
    pub(crate) bus: Vec<usize>,
    pub(crate) gens: Vec<usize>,
    pub(crate) branch: Vec<usize>,
}

/// A network case: the system base and the bus, branch and generator tables.
///
/// The public tables may be edited (e.g. to change a load); call [`Network::validate`]
/// afterwards, and [`Network::reindex`] if bus numbers or their order changed. The solvers
/// validate the network themselves and never rely on a stale index.
#[derive(Debug, Clone, PartialEq)]
pub struct Network {
    /// Case name (the MATPOWER function name, or the one given to [`Network::new`]).
    pub name: String,
    /// System base, MVA.
    pub base_mva: f64,
    pub buses: Vec<Bus>,
    pub branches: Vec<Branch>,
    pub gens: Vec<Generator>,
    /// External bus number → index into `buses`.
    index: HashMap<u32, usize>,
    /// Source file and row lines, for error messages.
    src: SourceLines,
}

impl Network {
    /// Build and validate a network from tables (no file: errors name the network).
    pub fn new(
        name: &str,
        base_mva: f64,
        buses: Vec<Bus>,
        branches: Vec<Branch>,
        gens: Vec<Generator>,
    ) -> Result<Network, GridError> {
        let src = SourceLines {
            file: format!("network `{name}`"),
            ..SourceLines::default()
        };
        Self::with_source(name.to_string(), base_mva, buses, branches, gens, src)
    }

    pub(crate) fn with_source(
        name: String,
        base_mva: f64,
        buses: Vec<Bus>,
        branches: Vec<Branch>,
        gens: Vec<Generator>,
        src: SourceLines,
    ) -> Result<Network, GridError> {
        let mut net = Network {
            name,
            base_mva,
            buses,
            branches,
            gens,
            index: HashMap::new(),
            src,
        };
        net.validate()?;
        net.reindex();
        Ok(net)
    }

    /// Read a MATPOWER case file (format version 2).
    pub fn from_matpower_file(path: &Path) -> Result<Network, GridError> {
        let text = std::fs::read_to_string(path).map_err(|e| GridError::Io {
            file: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_matpower_str(&text, &path.display().to_string())
    }

    /// Parse MATPOWER case text; `source_name` names it in error messages. A leading
    /// UTF-8 byte-order mark (some editors write one) is skipped, as the TOML reader does.
    ///
    /// A carriage return that ends a line alone (classic Mac line ends) is refused with
    /// its line: the reader would see one line and find no case data in it.
    pub fn from_matpower_str(text: &str, source_name: &str) -> Result<Network, GridError> {
        if let Some(line) = lone_cr_line(text) {
            return Err(GridError::Parse {
                file: source_name.to_string(),
                line,
                field: "line end".into(),
                message: "a carriage return (CR) alone ends this line (classic Mac line \
                          ends): save the case file with LF or CR LF line ends"
                    .into(),
            });
        }
        crate::matpower::parse(text.strip_prefix('\u{feff}').unwrap_or(text), source_name)
    }

    /// Dense index of the bus with external number `id`.
    pub fn bus_index(&self, id: u32) -> Option<usize> {
        match self.index.get(&id) {
            Some(&i) if self.buses.get(i).is_some_and(|b| b.id == id) => Some(i),
            // The tables were edited after construction: fall back to a scan.
            _ => self.buses.iter().position(|b| b.id == id),
        }
    }

    /// Index of the first branch joining buses `from` and `to`, in either orientation.
    pub fn branch_index(&self, from: u32, to: u32) -> Option<usize> {
        self.branches
            .iter()
            .position(|b| (b.from == from && b.to == to) || (b.from == to && b.to == from))
    }

    /// Rebuild the bus-number index after the bus table was edited.
    pub fn reindex(&mut self) {
        self.index = self
            .buses
            .iter()
            .enumerate()
            .map(|(i, b)| (b.id, i))
            .collect();
    }

    /// The source name used in error messages (file path or `network \`name\``).
    pub fn source(&self) -> &str {
        &self.src.file
    }

    pub(crate) fn bus_line(&self, i: usize) -> usize {
        self.src.bus.get(i).copied().unwrap_or(0)
    }
    /// The source line of generator `i` (`net.gens` order; 0 = unknown), for messages.
    pub fn gen_line(&self, i: usize) -> usize {
        self.src.gens.get(i).copied().unwrap_or(0)
    }
    pub(crate) fn branch_line(&self, i: usize) -> usize {
        self.src.branch.get(i).copied().unwrap_or(0)
    }

    /// Check the data: finite values, unique bus numbers, branches and generators on known
    /// buses, physical branch impedances. Slack-bus rules are checked by the power flow
    /// (they depend on the slack override).
    pub fn validate(&self) -> Result<(), GridError> {
        let file = &self.src.file;
        if !(self.base_mva.is_finite() && self.base_mva > 0.0) {
            return Err(GridError::Parse {
                file: file.clone(),
                line: self.src.base_mva,
                field: "mpc.baseMVA".into(),
                message: format!("must be a positive number, got {}", self.base_mva),
            });
        }
        if self.buses.is_empty() {
            return Err(GridError::Parse {
                file: file.clone(),
                line: 0,
                field: "mpc.bus".into(),
                message: "the network has no buses".into(),
            });
        }
        let mut seen: HashMap<u32, usize> = HashMap::with_capacity(self.buses.len());
        for (i, bus) in self.buses.iter().enumerate() {
            let line = self.bus_line(i);
            let perr = |field: &str, message: String| GridError::Parse {
                file: file.clone(),
                line,
                field: format!("mpc.bus {field}"),
                message,
            };
            if let Some(&first) = seen.get(&bus.id) {
                let at = match self.bus_line(first) {
                    0 => format!("row {}", first + 1),
                    l => format!("line {l}"),
                };
                return Err(perr(
                    "column 1 (BUS_I)",
                    format!("duplicate bus number {} (first defined at {at})", bus.id),
                ));
            }
            seen.insert(bus.id, i);
            for (name, v) in [
                ("column 3 (PD)", bus.pd),
                ("column 4 (QD)", bus.qd),
                ("constant-current P (PI)", bus.pi),
                ("constant-current Q (QI)", bus.qi),
                ("column 5 (GS)", bus.gs),
                ("column 6 (BS)", bus.bs),
                ("column 9 (VA)", bus.va_deg),
            ] {
                if !v.is_finite() {
                    return Err(perr(
                        name,
                        format!("bus {}: must be finite, got {v}", bus.id),
                    ));
                }
            }
            if !(bus.vm.is_finite() && bus.vm > 0.0) {
                return Err(perr(
                    "column 8 (VM)",
                    format!("bus {}: must be a positive voltage, got {}", bus.id, bus.vm),
                ));
            }
            if !(bus.base_kv.is_finite() && bus.base_kv >= 0.0) {
                return Err(perr(
                    "column 10 (BASE_KV)",
                    format!("bus {}: must be ≥ 0, got {}", bus.id, bus.base_kv),
                ));
            }
        }
        for (k, br) in self.branches.iter().enumerate() {
            let line = self.branch_line(k);
            for (field, bus) in [("column 1 (F_BUS)", br.from), ("column 2 (T_BUS)", br.to)] {
                if !seen.contains_key(&bus) {
                    return Err(GridError::UnknownBus {
                        file: file.clone(),
                        line,
                        field: format!("mpc.branch {field}"),
                        bus,
                    });
                }
            }
            let berr = |field: &str, message: String| GridError::InvalidBranch {
                file: file.clone(),
                line,
                from: br.from,
                to: br.to,
                field: format!("mpc.branch {field}"),
                message,
            };
            if br.from == br.to {
                return Err(berr(
                    "column 2 (T_BUS)",
                    "a branch must join two different buses".into(),
                ));
            }
            for (name, v) in [
                ("column 3 (BR_R)", br.r),
                ("column 4 (BR_X)", br.x),
                ("column 5 (BR_B)", br.b),
                ("column 9 (TAP)", br.ratio),
                ("column 10 (SHIFT)", br.angle_deg),
            ] {
                if !v.is_finite() {
                    return Err(berr(name, format!("must be finite, got {v}")));
                }
            }
            // A negative resistance is what network equivalents and the star branches of
            // three-winding transformers carry (PEGASE: 75 branches of case9241pegase,
            // |r| ≤ 0.51·|x|; ACTIVSg10k: 178, |r| ≤ 0.051·|x|), and the network
            // equations take it; one that outweighs the reactance is no such equivalent
            // but a slip of sign or column, refused.
            if br.r < 0.0 && -br.r > br.x.abs() {
                return Err(berr(
                    "column 3 (BR_R)",
                    format!(
                        "negative resistance {} pu larger in magnitude than the reactance \
                         {} pu (an equivalent's negative resistance is smaller)",
                        br.r, br.x
                    ),
                ));
            }
            if br.r == 0.0 && br.x == 0.0 {
                return Err(berr(
                    "column 4 (BR_X)",
                    "zero series impedance (r = x = 0): the branch admittance is infinite; \
                     give a non-zero reactance or merge the two buses"
                        .into(),
                ));
            }
            if br.ratio <= 0.0 {
                return Err(berr(
                    "column 9 (TAP)",
                    format!(
                        "tap ratio must be positive (0 in the file means 1), got {}",
                        br.ratio
                    ),
                ));
            }
        }
        for (g, gen_) in self.gens.iter().enumerate() {
            let line = self.gen_line(g);
            if !seen.contains_key(&gen_.bus) {
                return Err(GridError::UnknownBus {
                    file: file.clone(),
                    line,
                    field: "mpc.gen column 1 (GEN_BUS)".into(),
                    bus: gen_.bus,
                });
            }
            let gerr = |field: &str, message: String| GridError::InvalidGenerator {
                file: file.clone(),
                line,
                bus: gen_.bus,
                field: format!("mpc.gen {field}"),
                message,
            };
            for (name, v) in [("column 2 (PG)", gen_.pg), ("column 3 (QG)", gen_.qg)] {
                if !v.is_finite() {
                    return Err(gerr(name, format!("must be finite, got {v}")));
                }
            }
            if !(gen_.mbase.is_finite() && gen_.mbase >= 0.0) {
                return Err(gerr(
                    "column 7 (MBASE)",
                    format!(
                        "the machine base must be ≥ 0 MVA (0: the system base), got {}",
                        gen_.mbase
                    ),
                ));
            }
            if gen_.in_service && !(gen_.vg.is_finite() && gen_.vg > 0.0) {
                return Err(gerr(
                    "column 6 (VG)",
                    format!("voltage set-point must be positive, got {}", gen_.vg),
                ));
            }
        }
        Ok(())
    }
}

/// Series admittance and the four π-model terms of a branch (MATPOWER `makeYbus`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BranchAdmittance {
    pub(crate) yff: Complex64,
    pub(crate) yft: Complex64,
    pub(crate) ytf: Complex64,
    pub(crate) ytt: Complex64,
}

impl BranchAdmittance {
    /// π model with tap `t = ratio·e^{jθ}` at the from end:
    /// `ys = 1/(r + jx)`, `Ytt = ys + j b/2`, `Yff = Ytt/|t|²`, `Yft = −ys/t*`, `Ytf = −ys/t`.
    pub(crate) fn new(r: f64, x: f64, b: f64, ratio: f64, angle_deg: f64) -> Self {
        let ys = Complex64::new(r, x).inv();
        let t = Complex64::from_polar(ratio, angle_deg.to_radians());
        let ytt = ys + Complex64::new(0.0, b / 2.0);
        BranchAdmittance {
            yff: ytt / t.norm_sqr(),
            yft: -ys / t.conj(),
            ytf: -ys / t,
            ytt,
        }
    }
}

impl Branch {
    pub(crate) fn admittance(&self) -> BranchAdmittance {
        BranchAdmittance::new(self.r, self.x, self.b, self.ratio, self.angle_deg)
    }

    /// Complex power flowing into the branch at the from end and at the to end, pu on the
    /// system base, for terminal voltages `v_from`, `v_to` (pu):
    /// `S_f = V_f·conj(Yff V_f + Yft V_t)`, `S_t = V_t·conj(Ytf V_f + Ytt V_t)` (MATPOWER
    /// π model with tap). `S_f + S_t` is the branch's loss (series I²r and charging).
    /// An out-of-service branch carries nothing: `(0, 0)`.
    pub fn flows(&self, v_from: Complex64, v_to: Complex64) -> (Complex64, Complex64) {
        if !self.in_service {
            return (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
        }
        let y = self.admittance();
        let i_f = y.yff * v_from + y.yft * v_to;
        let i_t = y.ytf * v_from + y.ytt * v_to;
        (v_from * i_f.conj(), v_to * i_t.conj())
    }
}

/// The 1-based line ended by the first carriage return not followed by a line feed.
pub fn lone_cr_line(text: &str) -> Option<usize> {
    text.char_indices()
        .find(|&(i, c)| c == '\r' && !text[i + 1..].starts_with('\n'))
        .map(|(i, _)| 1 + text[..i].matches('\n').count())
}
