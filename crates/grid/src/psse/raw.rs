//! PSS/E RAW reader (versions 32 and 33) into an excite [`Network`].
//!
//! Conversion rules (pu on the RAW's SBASE, MATPOWER units in the network):
//! - Buses: IDE 1 → PQ, 2 → PV, 3 → slack; IDE 4 (isolated) buses are left out, with every
//!   element connected to them ([`Skipped`]). VM, VA are kept as the stored solution.
//! - Loads (STATUS = 1, summed per bus): PL + jQL → `pd, qd` (constant power), IP + jIQ →
//!   `pi, qi` (constant current, MW/MVAr at 1 pu), YP + jYQ → `gs += YP`, `bs += YQ`
//!   (PSS/E's YQ is negative for an inductive load, as its manual says: injected MVAr at
//!   1 pu, the sign of excite's `bs`; measured: the 240-bus WECC's stored solution is
//!   reproduced to 9.5e-6 pu with `bs += YQ` and misses by 7.7e-2 pu with `bs −= YQ`).
//!   IQ, unlike YQ, is positive for an inductive load (consumed, the sign of `qi`).
//! - Fixed shunts (STATUS = 1): `gs += GL`, `bs += BL`. Switched shunts (STAT = 1): their
//!   initial susceptance, `bs += BINIT` (no switching).
//! - Branches: R, X, B on the system base; the line shunts GI + jBI, GJ + jBJ become bus
//!   shunts at I and J (MW/MVAr = pu·SBASE) while the branch is in service.
//! - Two-winding transformers: bus I —(t1 = WINDV1·e^{jANG1})— Z —(t2 = WINDV2)— bus J is
//!   the π branch with tap `t1/t2` at I and series impedance `Z·t2²` (the impedance seen
//!   from J: `I_J = (V_J − V_I·t2/t1)/(Z t2²)`); the magnetizing admittance at bus I.
//! - Three-winding transformers: a star with an internal bus, numbered after the largest
//!   RAW bus number in the order of the records (`max + 1`, `max + 2`, …) and started at
//!   VMSTAR, ANSTAR; winding k is a branch from its bus (tap t_k = WINDVk·e^{jANGk}) to
//!   the star with `Z_1 = (Z12 + Z31 − Z23)/2`, `Z_2 = (Z12 + Z23 − Z31)/2`,
//!   `Z_3 = (Z23 + Z31 − Z12)/2`; the magnetizing admittance at the star bus. STAT 2, 3, 4
//!   take winding 2, 3, 1 out of service.
//! - Codes: CW 1 (WINDV in pu of the bus base kV), 2 (kV), 3 (pu of NOMV); CZ 1 (pu on
//!   SBASE), 2 (pu on the winding's SBASE), 3 (load loss in W and |Z| in pu on the
//!   winding's SBASE); CM 1 (G, B in pu on SBASE), 2 (no-load loss in W, exciting current
//!   in pu on the winding's SBASE: `G = W/(10⁶·SBASE)`, `B = −√(I²·(SBASE12/SBASE)² − G²)`).
//!   CZ 2 and 3 are refused when a winding's NOMV differs from its bus's base kV (the
//!   impedance's voltage base would differ from the bus base), naming the field.
//! - Generators (STAT = 1): PG, QG, VS as the network's `pg, qg, vg`; MBASE and the source
//!   impedance ZR + jZX (pu on MBASE) in [`RawMachine`]. A generator step-up impedance
//!   (RT, XT ≠ 0) is refused. excite's power flow enforces no reactive limits and
//!   regulates no remote bus, so the stored solution's controls are represented
//!   ([`RawCase::notes`], one per bus): a PV bus whose stored ΣQG is at ΣQT or ΣQB is PQ
//!   at that QG; a machine regulating a remote bus (IREG) holds its own bus at its
//!   stored VM — refused when the stored remote voltage is not VS (no solved case).
//! - Out-of-service elements are left out and listed in [`RawCase::skipped`]; areas, zones,
//!   owners, inter-area transfers and multi-section line groupings carry no network data
//!   and are skipped likewise (one entry per section); DC lines, FACTS devices, GNE
//!   devices, induction machines and impedance correction tables in use are refused
//!   (section and lines).

use std::collections::HashMap;
use std::path::Path;

use num_complex::Complex64;

use super::{excerpt, machine_name, split_fields};
use crate::network::SourceLines;
use crate::{Branch, Bus, BusType, Generator, GridError, Network};

/// A generator's machine data from the RAW, in the order of `network.gens`.
#[derive(Debug, Clone, PartialEq)]
pub struct RawMachine {
    /// RAW bus number (I).
    pub bus: u32,
    /// Machine identifier (ID), blanks trimmed.
    pub id: String,
    /// excite's name for the machine, `G<bus>-<id>`.
    pub name: String,
    /// Machine base, MVA (MBASE; 0 in the file means SBASE).
    pub mbase: f64,
    /// Source impedance ZR + jZX, pu on MBASE (ZSORCE).
    pub zsource: Complex64,
    /// Line of the generator record.
    pub line: usize,
}

/// The internal star bus of a three-winding transformer.
#[derive(Debug, Clone, PartialEq)]
pub struct StarBus {
    /// The bus number given to it (after the largest RAW bus number).
    pub id: u32,
    /// The transformer's buses I, J, K and circuit.
    pub windings: [u32; 3],
    pub ckt: String,
    /// Line of the transformer record.
    pub line: usize,
}

/// A record (or a section) that is not part of the network, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct Skipped {
    /// RAW section, e.g. `LOAD`.
    pub section: &'static str,
    /// Line of the record (of the first record for a whole section).
    pub line: usize,
    /// What and why, e.g. `load 1 at bus 7: out of service (STATUS = 0)`.
    pub reason: String,
}

/// A PSS/E RAW case read into an excite network.
#[derive(Debug, Clone, PartialEq)]
pub struct RawCase {
    pub network: Network,
    /// RAW revision (REV of the case identification record).
    pub version: u32,
    /// System base frequency, Hz (BASFRQ; 0 or absent: 60).
    pub frequency_hz: f64,
    /// Machine data per entry of `network.gens`.
    pub machines: Vec<RawMachine>,
    /// Star buses of the three-winding transformers.
    pub star_buses: Vec<StarBus>,
    /// Everything read but not turned into network data.
    pub skipped: Vec<Skipped>,
    /// How the stored solution's generator controls were represented (one line each,
    /// `file:line: …`): buses at a reactive limit made PQ, remote regulation held locally.
    pub notes: Vec<String>,
    /// The buses those notes changed, with their machines' VS: what
    /// [`RawCase::network_at_set_points`] restores.
    set_points: Vec<SetPoint>,
}

/// A PV bus of the RAW whose stored control the network represents otherwise.
#[derive(Debug, Clone, PartialEq)]
struct SetPoint {
    bus: usize,
    /// (index into `network.gens`, VS).
    vs: Vec<(usize, f64)>,
}

impl RawCase {
    /// The network with every PV bus of the RAW held at its machines' VS, ignoring the
    /// stored solution's reactive limits and remote regulation — the operating point
    /// ANDES (2.0.0, default `PV.config.pv2pq = 0`) and MATPOWER's `psse2mpc` compute,
    /// not the RAW's stored one. Machines on one bus regulating different remote buses
    /// keep the first one's VS.
    pub fn network_at_set_points(&self) -> Network {
        let mut net = self.network.clone();
        for sp in &self.set_points {
            net.buses[sp.bus].kind = BusType::Pv;
            let v0 = sp.vs[0].1;
            for &(g, _) in &sp.vs {
                net.gens[g].vg = v0;
            }
        }
        net
    }
}

/// The generator data the control conversion needs.
struct GenMeta {
    qt: f64,
    qb: f64,
    remote: Option<u32>,
}

/// Reactive output within this of a limit counts as at the limit, MVAr (the RAW stores
/// QG with four decimals).
const Q_LIMIT_TOL: f64 = 5e-3;
/// A remote bus's stored |V| within this of VS is held, pu (the RAW stores VM with five
/// decimals).
const V_SET_TOL: f64 = 1e-4;

/// Represent the stored solution's generator controls in excite's power flow, which
/// holds every PV bus at its machines' VS and enforces no reactive limits:
/// - a PV bus whose machines' stored ΣQG is at ΣQT or ΣQB (PSS/E switched it to PQ) is a
///   PQ bus with the stored QG as fixed injections;
/// - a machine regulating a remote bus (IREG) holds its own bus at that bus's stored
///   VM, provided the stored solution holds the remote bus at VS (otherwise the stored
///   case is not a solved one and the record is refused).
fn stored_controls(
    cx: &Cx,
    buses: &mut [Bus],
    index: &HashMap<u32, usize>,
    gens: &mut [Generator],
    meta: &[GenMeta],
    lines: &[usize],
) -> Result<(Vec<String>, Vec<SetPoint>), GridError> {
    let mut notes = Vec::new();
    let mut set_points = Vec::new();
    let mut at: HashMap<usize, Vec<usize>> = HashMap::new();
    for (g, gen_) in gens.iter().enumerate() {
        at.entry(index[&gen_.bus]).or_default().push(g);
    }
    let mut order: Vec<usize> = at.keys().copied().collect();
    order.sort_unstable();
    for b in order {
        let gs = &at[&b];
        if buses[b].kind != BusType::Pv {
            continue;
        }
        let q: f64 = gs.iter().map(|&g| gens[g].qg).sum();
        let qt: f64 = gs.iter().map(|&g| meta[g].qt).sum();
        let qb: f64 = gs.iter().map(|&g| meta[g].qb).sum();
        let limit = if (q - qt).abs() <= Q_LIMIT_TOL {
            Some(("QT", qt))
        } else if (q - qb).abs() <= Q_LIMIT_TOL {
            Some(("QB", qb))
        } else {
            None
        };
        if let Some((name, v)) = limit {
            buses[b].kind = BusType::Pq;
            set_points.push(SetPoint {
                bus: b,
                vs: gs.iter().map(|&g| (g, gens[g].vg)).collect(),
            });
            notes.push(format!(
                "{}:{}: bus {}: its machines' stored QG = {q} MVAr is at their limit {name} = \
                 {v} MVAr: a PQ bus with QG fixed (PSS/E's limit switching)",
                cx.file, lines[gs[0]], buses[b].id
            ));
            continue;
        }
        let remote: Vec<usize> = gs
            .iter()
            .copied()
            .filter(|&g| meta[g].remote.is_some())
            .collect();
        let Some(&g0) = remote.first() else { continue };
        let rb = meta[g0].remote.expect("remote");
        let vs = gens[g0].vg;
        let vr = buses[index[&rb]].vm;
        if (vr - vs).abs() > V_SET_TOL {
            return Err(cx.err(
                lines[g0],
                "GENERATOR DATA field 8 (IREG)".into(),
                format!(
                    "machine at bus {}: regulates bus {rb} (IREG) to VS = {vs} pu, but the \
                     stored solution has {vr} pu there: excite's power flow cannot regulate a \
                     remote bus, and the stored case is not a solved one to hold",
                    buses[b].id
                ),
            ));
        }
        let vm = buses[b].vm;
        set_points.push(SetPoint {
            bus: b,
            vs: gs.iter().map(|&g| (g, gens[g].vg)).collect(),
        });
        for &g in gs {
            gens[g].vg = vm;
        }
        notes.push(format!(
            "{}:{}: bus {}: its machine(s) regulate bus {rb} to VS = {vs} pu (IREG); held at the \
             generator bus's stored VM = {vm} pu instead, which the stored solution gives",
            cx.file, lines[g0], buses[b].id
        ));
    }
    Ok((notes, set_points))
}

/// RAW sections of versions 32 and 33, in file order.
const SECTIONS: [&str; 19] = [
    "BUS",
    "LOAD",
    "FIXED SHUNT",
    "GENERATOR",
    "BRANCH",
    "TRANSFORMER",
    "AREA",
    "TWO-TERMINAL DC",
    "VSC DC LINE",
    "IMPEDANCE CORRECTION",
    "MULTI-TERMINAL DC",
    "MULTI-SECTION LINE",
    "ZONE",
    "INTER-AREA TRANSFER",
    "OWNER",
    "FACTS DEVICE",
    "SWITCHED SHUNT",
    "GNE DEVICE",
    "INDUCTION MACHINE",
];

/// Sections without network data: skipped (one [`Skipped`] entry each).
const NO_NETWORK_DATA: [&str; 5] = [
    "AREA",
    "ZONE",
    "INTER-AREA TRANSFER",
    "OWNER",
    "MULTI-SECTION LINE",
];

/// One data line of a section.
struct Rec<'a> {
    fields: Vec<String>,
    line: usize,
    text: &'a str,
}

/// Reading context: the file name and the section for error messages.
struct Cx<'a> {
    file: &'a str,
}

impl Cx<'_> {
    fn err(&self, line: usize, field: String, message: String) -> GridError {
        GridError::Parse {
            file: self.file.to_string(),
            line,
            field,
            message,
        }
    }

    fn field_name(section: &str, i: usize, name: &str) -> String {
        format!("{section} DATA field {} ({name})", i + 1)
    }

    /// Field `i` as a number; absent or empty → `default` (PSS/E's documented default).
    fn num(
        &self,
        r: &Rec,
        section: &str,
        i: usize,
        name: &str,
        default: f64,
    ) -> Result<f64, GridError> {
        match r.fields.get(i).map(String::as_str) {
            None | Some("") => Ok(default),
            Some(s) => match s.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(self.err(
                    r.line,
                    Self::field_name(section, i, name),
                    format!(
                        "{s:?} is not a finite number (record `{}`)",
                        excerpt(r.text)
                    ),
                )),
            },
        }
    }

    /// Field `i` as a required number.
    fn req(&self, r: &Rec, section: &str, i: usize, name: &str) -> Result<f64, GridError> {
        match r.fields.get(i).map(String::as_str) {
            None | Some("") => Err(self.err(
                r.line,
                Self::field_name(section, i, name),
                format!("missing (record `{}`)", excerpt(r.text)),
            )),
            Some(_) => self.num(r, section, i, name, 0.0),
        }
    }

    /// Field `i` as an integer code (a number with no fractional part).
    fn int(
        &self,
        r: &Rec,
        section: &str,
        i: usize,
        name: &str,
        default: i64,
    ) -> Result<i64, GridError> {
        let v = self.num(r, section, i, name, default as f64)?;
        if v.fract() != 0.0 || v.abs() > 1e15 {
            return Err(self.err(
                r.line,
                Self::field_name(section, i, name),
                format!("{v} is not an integer (record `{}`)", excerpt(r.text)),
            ));
        }
        Ok(v as i64)
    }

    /// Field `i` as a bus number (1 to 999 997 in PSS/E; a negative sign marks the
    /// metered end of a branch and is dropped).
    fn bus(&self, r: &Rec, section: &str, i: usize, name: &str) -> Result<u32, GridError> {
        let v = self.int(r, section, i, name, 0)?.unsigned_abs();
        if v == 0 || v > u32::MAX as u64 / 2 {
            return Err(self.err(
                r.line,
                Self::field_name(section, i, name),
                format!(
                    "bus number {v} is out of range (record `{}`)",
                    excerpt(r.text)
                ),
            ));
        }
        Ok(v as u32)
    }

    fn text(r: &Rec, i: usize, default: &str) -> String {
        match r.fields.get(i) {
            Some(s) if !s.is_empty() => s.trim().to_string(),
            _ => default.to_string(),
        }
    }
}

/// Whether a line that starts a record ends its section instead: first field `0` (or
/// `Q`, the end of all data: `Some(true)`).
fn is_terminator(fields: &[String]) -> Option<bool> {
    match fields.first().map(|s| s.trim()) {
        Some("Q") | Some("q") => Some(true),
        Some("0") => Some(false),
        _ => None,
    }
}

/// The kept data per bus while the network is assembled.
#[derive(Default, Clone)]
struct BusAcc {
    pd: f64,
    qd: f64,
    pi: f64,
    qi: f64,
    gs: f64,
    bs: f64,
}

/// The bus index of an element that is in service on a kept bus; otherwise `None`, after
/// listing the element (`what`) in `skipped` with the reason.
fn in_use(
    skipped: &mut Vec<Skipped>,
    section: &'static str,
    line: usize,
    what: String,
    bus: Option<usize>,
    status: bool,
    status_field: &str,
) -> Option<usize> {
    let reason = match (bus, status) {
        (Some(k), true) => return Some(k),
        (None, _) => format!("{what}: on an isolated bus"),
        (_, false) => format!("{what}: out of service ({status_field} = 0)"),
    };
    skipped.push(Skipped {
        section,
        line,
        reason,
    });
    None
}

impl RawCase {
    /// Read a RAW file.
    pub fn from_file(path: &Path) -> Result<RawCase, GridError> {
        let text = super::read_text(path)?;
        Self::from_str(&text, &path.display().to_string())
    }

    /// Parse RAW text; `source_name` names it in error messages.
    #[allow(clippy::should_implement_trait)]
    pub fn from_str(text: &str, source_name: &str) -> Result<RawCase, GridError> {
        let cx = Cx { file: source_name };
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        if let Some(line) = crate::lone_cr_line(text) {
            return Err(cx.err(
                line,
                "line end".into(),
                "a carriage return (CR) alone ends this line: save the RAW file with LF or \
                 CR LF line ends"
                    .into(),
            ));
        }
        let lines: Vec<&str> = text.lines().collect();
        if lines.len() < 3 {
            return Err(cx.err(
                lines.len().max(1),
                "case identification".into(),
                "a RAW file starts with three case identification lines".into(),
            ));
        }
        // Case identification: IC, SBASE, REV, XFRRAT, NXFRAT, BASFRQ.
        let head = Rec {
            fields: split_fields(lines[0]).0,
            line: 1,
            text: lines[0],
        };
        const CASE: &str = "CASE IDENTIFICATION";
        let ic = cx.int(&head, CASE, 0, "IC", 0)?;
        if ic != 0 {
            return Err(cx.err(
                1,
                Cx::field_name(CASE, 0, "IC"),
                format!("IC = {ic} (a change case to add to another) is not supported: give a base case (IC = 0)"),
            ));
        }
        let sbase = cx.num(&head, CASE, 1, "SBASE", 100.0)?;
        if sbase <= 0.0 {
            return Err(cx.err(
                1,
                Cx::field_name(CASE, 1, "SBASE"),
                format!("must be positive, got {sbase}"),
            ));
        }
        let rev = cx.int(&head, CASE, 2, "REV", 33)?;
        if !(rev == 32 || rev == 33) {
            return Err(cx.err(
                1,
                Cx::field_name(CASE, 2, "REV"),
                format!(
                    "RAW version {rev} is not supported (versions 32 and 33 are; save the case \
                     from PSS/E as version 33)"
                ),
            ));
        }
        let basfrq = cx.num(&head, CASE, 5, "BASFRQ", 60.0)?;
        let frequency_hz = if basfrq > 0.0 { basfrq } else { 60.0 };
        let name = lines[1].trim().to_string();

        // Split the data lines into sections.
        let mut sections: Vec<Vec<Rec>> = (0..SECTIONS.len()).map(|_| Vec::new()).collect();
        let mut s = 0usize;
        let mut ended = false;
        // Lines still to come of a multi-line transformer record (never terminators).
        let mut continuation = 0usize;
        let transformer = SECTIONS
            .iter()
            .position(|&n| n == "TRANSFORMER")
            .expect("section");
        for (k, &line) in lines.iter().enumerate().skip(3) {
            let (fields, _) = split_fields(line);
            if fields.is_empty() {
                continue; // blank or comment-only line
            }
            if ended {
                break;
            }
            if continuation > 0 {
                continuation -= 1;
                sections[s].push(Rec {
                    fields,
                    line: k + 1,
                    text: line,
                });
                continue;
            }
            if let Some(all) = is_terminator(&fields) {
                if all {
                    ended = true;
                    continue;
                }
                s += 1;
                continue;
            }
            if s >= SECTIONS.len() {
                // Data past the last section of a version 32/33 file: not read silently.
                return Err(cx.err(
                    k + 1,
                    "RAW sections".into(),
                    format!(
                        "data after the last section ({} DATA) of a version-{rev} RAW file \
                         (`{}`): a record too many, or a file of another version",
                        SECTIONS[SECTIONS.len() - 1],
                        excerpt(line)
                    ),
                ));
            }
            if s == transformer {
                // K = 0 (or absent): two windings, 4 lines; otherwise three, 5 lines.
                let three = fields
                    .get(2)
                    .and_then(|f| f.parse::<f64>().ok())
                    .is_some_and(|v| v != 0.0);
                continuation = if three { 4 } else { 3 };
            }
            sections[s].push(Rec {
                fields,
                line: k + 1,
                text: line,
            });
        }
        let mut skipped = Vec::new();
        let sec = |name: &str| SECTIONS.iter().position(|&n| n == name).expect("section");
        for &name in &NO_NETWORK_DATA {
            let recs = &sections[sec(name)];
            if let (Some(first), Some(last)) = (recs.first(), recs.last()) {
                skipped.push(Skipped {
                    section: name,
                    line: first.line,
                    reason: format!(
                        "{name} DATA (lines {}–{}): no network data, skipped",
                        first.line, last.line
                    ),
                });
            }
        }
        for name in [
            "TWO-TERMINAL DC",
            "VSC DC LINE",
            "MULTI-TERMINAL DC",
            "FACTS DEVICE",
            "GNE DEVICE",
            "INDUCTION MACHINE",
        ] {
            let recs = &sections[sec(name)];
            if let (Some(first), Some(last)) = (recs.first(), recs.last()) {
                return Err(cx.err(
                    first.line,
                    format!("{name} DATA"),
                    format!(
                        "{} line(s) of {name} data (lines {}–{}): excite does not model this \
                         equipment; remove it from the case (or replace it by equivalent \
                         injections) to import the rest",
                        recs.len(),
                        first.line,
                        last.line
                    ),
                ));
            }
        }
        let has_impedance_tables = !sections[sec("IMPEDANCE CORRECTION")].is_empty();

        // Buses.
        const BUS: &str = "BUS";
        let mut buses: Vec<Bus> = Vec::new();
        let mut bus_lines = Vec::new();
        let mut index: HashMap<u32, usize> = HashMap::new();
        let mut isolated: HashMap<u32, usize> = HashMap::new();
        let mut max_id = 0u32;
        for r in &sections[sec(BUS)] {
            let id = cx.bus(r, BUS, 0, "I")?;
            max_id = max_id.max(id);
            let base_kv = cx.num(r, BUS, 2, "BASKV", 0.0)?;
            let ide = cx.int(r, BUS, 3, "IDE", 1)?;
            let vm = cx.num(r, BUS, 7, "VM", 1.0)?;
            let va = cx.num(r, BUS, 8, "VA", 0.0)?;
            if let Some(&first) = index.get(&id).or(isolated.get(&id)) {
                return Err(cx.err(
                    r.line,
                    Cx::field_name(BUS, 0, "I"),
                    format!("duplicate bus number {id} (first defined at line {first})"),
                ));
            }
            let kind = match ide {
                1 => BusType::Pq,
                2 => BusType::Pv,
                3 => BusType::Slack,
                4 => {
                    isolated.insert(id, r.line);
                    skipped.push(Skipped {
                        section: BUS,
                        line: r.line,
                        reason: format!("bus {id}: isolated (IDE = 4)"),
                    });
                    continue;
                }
                v => {
                    return Err(cx.err(
                        r.line,
                        Cx::field_name(BUS, 3, "IDE"),
                        format!("bus {id}: type must be 1, 2, 3 or 4, got {v}"),
                    ));
                }
            };
            if vm <= 0.0 || base_kv < 0.0 {
                let (i, n, v) = if vm > 0.0 {
                    (2, "BASKV", base_kv)
                } else {
                    (7, "VM", vm)
                };
                return Err(cx.err(
                    r.line,
                    Cx::field_name(BUS, i, n),
                    format!("bus {id}: must be positive, got {v}"),
                ));
            }
            index.insert(id, buses.len());
            bus_lines.push(r.line);
            buses.push(Bus {
                id,
                kind,
                pd: 0.0,
                qd: 0.0,
                pi: 0.0,
                qi: 0.0,
                gs: 0.0,
                bs: 0.0,
                vm,
                va_deg: va,
                base_kv,
            });
        }
        let mut acc = vec![BusAcc::default(); buses.len()];
        // A bus reference: Ok(Some(index)), Ok(None) for an isolated bus, or an error.
        let lookup =
            |r: &Rec, section: &str, i: usize, name: &str| -> Result<Option<usize>, GridError> {
                let id = cx.bus(r, section, i, name)?;
                if let Some(&k) = index.get(&id) {
                    Ok(Some(k))
                } else if isolated.contains_key(&id) {
                    Ok(None)
                } else {
                    Err(cx.err(
                        r.line,
                        Cx::field_name(section, i, name),
                        format!("bus {id} is not in the BUS DATA"),
                    ))
                }
            };
        let on = |r: &Rec, section: &str, i: usize, name: &str| -> Result<bool, GridError> {
            match cx.int(r, section, i, name, 1)? {
                0 => Ok(false),
                1 => Ok(true),
                v => Err(cx.err(
                    r.line,
                    Cx::field_name(section, i, name),
                    format!("status must be 0 or 1, got {v}"),
                )),
            }
        };

        // Loads.
        const LOAD: &str = "LOAD";
        for r in &sections[sec(LOAD)] {
            let b = lookup(r, LOAD, 0, "I")?;
            let id = Cx::text(r, 1, "1");
            let bus = cx.bus(r, LOAD, 0, "I")?;
            let status = on(r, LOAD, 2, "STATUS")?;
            let v: Vec<f64> = [
                (5, "PL"),
                (6, "QL"),
                (7, "IP"),
                (8, "IQ"),
                (9, "YP"),
                (10, "YQ"),
            ]
            .iter()
            .map(|&(i, n)| cx.num(r, LOAD, i, n, 0.0))
            .collect::<Result<_, _>>()?;
            let what = format!("load {id} at bus {bus}");
            if let Some(k) = in_use(&mut skipped, LOAD, r.line, what, b, status, "STATUS") {
                let a = &mut acc[k];
                a.pd += v[0];
                a.qd += v[1];
                a.pi += v[2];
                a.qi += v[3];
                a.gs += v[4];
                a.bs += v[5];
            }
        }

        // Fixed shunts.
        const FSH: &str = "FIXED SHUNT";
        for r in &sections[sec(FSH)] {
            let b = lookup(r, FSH, 0, "I")?;
            let id = Cx::text(r, 1, "1");
            let bus = cx.bus(r, FSH, 0, "I")?;
            let status = on(r, FSH, 2, "STATUS")?;
            let gl = cx.num(r, FSH, 3, "GL", 0.0)?;
            let bl = cx.num(r, FSH, 4, "BL", 0.0)?;
            let what = format!("fixed shunt {id} at bus {bus}");
            if let Some(k) = in_use(&mut skipped, FSH, r.line, what, b, status, "STATUS") {
                acc[k].gs += gl;
                acc[k].bs += bl;
            }
        }

        // Switched shunts (versions 32, 33: I, MODSW, ADJM, STAT, VSWHI, VSWLO, SWREM,
        // RMPCT, 'RMIDNT', BINIT, N1, B1, …).
        const SSH: &str = "SWITCHED SHUNT";
        for r in &sections[sec(SSH)] {
            let b = lookup(r, SSH, 0, "I")?;
            let bus = cx.bus(r, SSH, 0, "I")?;
            let status = on(r, SSH, 3, "STAT")?;
            let binit = cx.num(r, SSH, 9, "BINIT", 0.0)?;
            let what = format!("switched shunt at bus {bus}");
            if let Some(k) = in_use(&mut skipped, SSH, r.line, what, b, status, "STAT") {
                acc[k].bs += binit;
            }
        }

        // Generators.
        const GEN: &str = "GENERATOR";
        let mut gens = Vec::new();
        let mut gen_lines = Vec::new();
        let mut machines = Vec::new();
        let mut machine_at: HashMap<(u32, String), usize> = HashMap::new();
        let mut gen_meta: Vec<GenMeta> = Vec::new();
        for r in &sections[sec(GEN)] {
            let b = lookup(r, GEN, 0, "I")?;
            let bus = cx.bus(r, GEN, 0, "I")?;
            let id = Cx::text(r, 1, "1");
            let pg = cx.num(r, GEN, 2, "PG", 0.0)?;
            let qg = cx.num(r, GEN, 3, "QG", 0.0)?;
            let vs = cx.num(r, GEN, 6, "VS", 1.0)?;
            let ireg = cx.int(r, GEN, 7, "IREG", 0)?;
            let mbase = cx.num(r, GEN, 8, "MBASE", sbase)?;
            let zr = cx.num(r, GEN, 9, "ZR", 0.0)?;
            let zx = cx.num(r, GEN, 10, "ZX", 1.0)?;
            let rt = cx.num(r, GEN, 11, "RT", 0.0)?;
            let xt = cx.num(r, GEN, 12, "XT", 0.0)?;
            let status = on(r, GEN, 14, "STAT")?;
            let what = format!("machine {id} at bus {bus}");
            if in_use(&mut skipped, GEN, r.line, what, b, status, "STAT").is_none() {
                continue;
            }
            if let Some(&first) = machine_at.get(&(bus, id.clone())) {
                return Err(cx.err(
                    r.line,
                    Cx::field_name(GEN, 1, "ID"),
                    format!("machine {id} at bus {bus} is defined twice (first at line {first})"),
                ));
            }
            if rt != 0.0 || xt != 0.0 {
                let (i, n, v) = if xt != 0.0 {
                    (12, "XT", xt)
                } else {
                    (11, "RT", rt)
                };
                return Err(cx.err(
                    r.line,
                    Cx::field_name(GEN, i, n),
                    format!(
                        "machine {id} at bus {bus}: a step-up transformer in the generator \
                         record ({n} = {v}) is not supported; model it as a transformer branch"
                    ),
                ));
            }
            let qt = cx.num(r, GEN, 4, "QT", 9999.0)?;
            let qb = cx.num(r, GEN, 5, "QB", -9999.0)?;
            let remote = if ireg != 0 && ireg.unsigned_abs() != bus as u64 {
                let rb = cx.bus(r, GEN, 7, "IREG")?;
                if !index.contains_key(&rb) {
                    return Err(cx.err(
                        r.line,
                        Cx::field_name(GEN, 7, "IREG"),
                        format!("regulated bus {rb} is not in the BUS DATA"),
                    ));
                }
                Some(rb)
            } else {
                None
            };
            if vs <= 0.0 {
                return Err(cx.err(
                    r.line,
                    Cx::field_name(GEN, 6, "VS"),
                    format!(
                        "machine {id} at bus {bus}: voltage set-point must be positive, got {vs}"
                    ),
                ));
            }
            let mbase = if mbase > 0.0 { mbase } else { sbase };
            machine_at.insert((bus, id.clone()), r.line);
            gens.push(Generator {
                bus,
                pg,
                qg,
                vg: vs,
                in_service: true,
                mbase,
            });
            gen_lines.push(r.line);
            gen_meta.push(GenMeta { qt, qb, remote });
            machines.push(RawMachine {
                bus,
                name: machine_name(bus, &id),
                id,
                mbase,
                zsource: Complex64::new(zr, zx),
                line: r.line,
            });
        }

        // Branches.
        const BR: &str = "BRANCH";
        let mut branches = Vec::new();
        let mut branch_lines = Vec::new();
        for r in &sections[sec(BR)] {
            let fi = lookup(r, BR, 0, "I")?;
            let ti = lookup(r, BR, 1, "J")?;
            let from = cx.bus(r, BR, 0, "I")?;
            let to = cx.bus(r, BR, 1, "J")?;
            let ckt = Cx::text(r, 2, "1");
            let rr = cx.req(r, BR, 3, "R")?;
            let x = cx.req(r, BR, 4, "X")?;
            let bch = cx.num(r, BR, 5, "B", 0.0)?;
            let sh: Vec<f64> = [(9, "GI"), (10, "BI"), (11, "GJ"), (12, "BJ")]
                .iter()
                .map(|&(i, n)| cx.num(r, BR, i, n, 0.0))
                .collect::<Result<_, _>>()?;
            let status = on(r, BR, 13, "ST")?;
            let what = format!("branch {from}-{to} circuit {ckt}");
            let (Some(fk), Some(tk)) = (fi, ti) else {
                in_use(&mut skipped, BR, r.line, what, None, status, "ST");
                continue;
            };
            if in_use(
                &mut skipped,
                BR,
                r.line,
                what.clone(),
                Some(fk),
                status,
                "ST",
            )
            .is_none()
            {
                continue;
            }
            if from == to {
                return Err(cx.err(
                    r.line,
                    Cx::field_name(BR, 1, "J"),
                    format!("{what}: joins a bus to itself"),
                ));
            }
            if rr == 0.0 && x == 0.0 {
                return Err(cx.err(
                    r.line,
                    Cx::field_name(BR, 4, "X"),
                    format!(
                        "{what}: zero impedance (R = X = 0): a zero-impedance line is not \
                         supported; give a small reactance or merge the buses"
                    ),
                ));
            }
            if rr < 0.0 {
                return Err(cx.err(
                    r.line,
                    Cx::field_name(BR, 3, "R"),
                    format!("{what}: negative resistance {rr}"),
                ));
            }
            acc[fk].gs += sh[0] * sbase;
            acc[fk].bs += sh[1] * sbase;
            acc[tk].gs += sh[2] * sbase;
            acc[tk].bs += sh[3] * sbase;
            branches.push(Branch {
                from,
                to,
                r: rr,
                x,
                b: bch,
                ratio: 1.0,
                angle_deg: 0.0,
                in_service: true,
            });
            branch_lines.push(r.line);
        }

        // Transformers: 4 lines (two windings) or 5 (three windings).
        const TR: &str = "TRANSFORMER";
        let recs = &sections[sec(TR)];
        let mut star_buses = Vec::new();
        let mut k = 0;
        while k < recs.len() {
            let r1 = &recs[k];
            let i = cx.bus(r1, TR, 0, "I")?;
            let j = cx.bus(r1, TR, 1, "J")?;
            let kb = cx.int(r1, TR, 2, "K", 0)?.unsigned_abs();
            let three = kb != 0;
            let n = if three { 5 } else { 4 };
            if k + n > recs.len() {
                return Err(cx.err(
                    r1.line,
                    format!("{TR} DATA"),
                    format!(
                        "the transformer record starting here needs {n} lines, the section has {}",
                        recs.len() - k
                    ),
                ));
            }
            let rs = &recs[k..k + n];
            k += n;
            let t = Transformer::read(&cx, rs, sbase, has_impedance_tables)?;
            let bus_ids: Vec<u32> = if three {
                vec![i, j, kb as u32]
            } else {
                vec![i, j]
            };
            let idx: Vec<Option<usize>> = (0..bus_ids.len())
                .map(|w| lookup(r1, TR, w, ["I", "J", "K"][w]))
                .collect::<Result<_, _>>()?;
            let what = if three {
                format!("transformer {i}-{j}-{kb} circuit {}", t.ckt)
            } else {
                format!("transformer {i}-{j} circuit {}", t.ckt)
            };
            if idx.iter().any(Option::is_none) {
                skipped.push(Skipped {
                    section: TR,
                    line: r1.line,
                    reason: format!("{what}: on an isolated bus"),
                });
                continue;
            }
            let idx: Vec<usize> = idx.into_iter().map(Option::unwrap).collect();
            if (1..idx.len()).any(|a| idx[..a].contains(&idx[a])) {
                return Err(cx.err(
                    r1.line,
                    format!("{TR} DATA"),
                    format!("{what}: two windings on the same bus"),
                ));
            }
            let base_kv: Vec<f64> = idx.iter().map(|&b| buses[b].base_kv).collect();
            let ratio = |w: usize| t.ratio(&cx, rs, w, base_kv[w]);
            if !three {
                if t.stat == 0 {
                    skipped.push(Skipped {
                        section: TR,
                        line: r1.line,
                        reason: format!("{what}: out of service (STAT = 0)"),
                    });
                    continue;
                }
                if t.stat != 1 {
                    return Err(cx.err(
                        r1.line,
                        Cx::field_name(TR, 11, "STAT"),
                        format!(
                            "{what}: a two-winding transformer's STAT must be 0 or 1, got {}",
                            t.stat
                        ),
                    ));
                }
                let z = t.z_pair(&cx, rs, 0, &base_kv)?;
                let t1 = ratio(0)?;
                let t2 = ratio(1)?;
                let zeff = z * t2 * t2;
                check_z(&cx, r1, &what, zeff)?;
                acc[idx[0]].gs += t.mag.re * sbase;
                acc[idx[0]].bs += t.mag.im * sbase;
                branches.push(Branch {
                    from: i,
                    to: j,
                    r: zeff.re,
                    x: zeff.im,
                    b: 0.0,
                    ratio: t1 / t2,
                    angle_deg: t.ang[0],
                    in_service: true,
                });
                branch_lines.push(r1.line);
                continue;
            }
            // Three windings: a star.
            let w_on = match t.stat {
                0 => [false; 3],
                1 => [true; 3],
                2 => [true, false, true],
                3 => [true, true, false],
                4 => [false, true, true],
                v => {
                    return Err(cx.err(
                        r1.line,
                        Cx::field_name(TR, 11, "STAT"),
                        format!("{what}: STAT must be 0 to 4, got {v}"),
                    ));
                }
            };
            if t.stat == 0 {
                skipped.push(Skipped {
                    section: TR,
                    line: r1.line,
                    reason: format!("{what}: out of service (STAT = 0)"),
                });
                continue;
            }
            let z12 = t.z_pair(&cx, rs, 0, &base_kv)?;
            let z23 = t.z_pair(&cx, rs, 1, &base_kv)?;
            let z31 = t.z_pair(&cx, rs, 2, &base_kv)?;
            let zw = [
                (z12 + z31 - z23) / 2.0,
                (z12 + z23 - z31) / 2.0,
                (z23 + z31 - z12) / 2.0,
            ];
            let star = max_id
                .checked_add(1 + star_buses.len() as u32)
                .filter(|&s| s < u32::MAX / 2)
                .ok_or_else(|| {
                    cx.err(
                        r1.line,
                        format!("{TR} DATA"),
                        "no bus number left for the star bus".into(),
                    )
                })?;
            let r2 = &rs[1];
            let vmstar = cx.num(r2, TR, 9, "VMSTAR", 1.0)?;
            let anstar = cx.num(r2, TR, 10, "ANSTAR", 0.0)?;
            star_buses.push(StarBus {
                id: star,
                windings: [i, j, kb as u32],
                ckt: t.ckt.clone(),
                line: r1.line,
            });
            bus_lines.push(r1.line);
            buses.push(Bus {
                id: star,
                kind: BusType::Pq,
                pd: 0.0,
                qd: 0.0,
                pi: 0.0,
                qi: 0.0,
                gs: t.mag.re * sbase,
                bs: t.mag.im * sbase,
                vm: if vmstar > 0.0 { vmstar } else { 1.0 },
                va_deg: anstar,
                base_kv: 0.0,
            });
            acc.push(BusAcc::default());
            for w in 0..3 {
                if !w_on[w] {
                    skipped.push(Skipped {
                        section: TR,
                        line: r1.line,
                        reason: format!(
                            "{what}: winding {} out of service (STAT = {})",
                            w + 1,
                            t.stat
                        ),
                    });
                    continue;
                }
                let tw = ratio(w)?;
                let zk = zw[w];
                // A star branch may have a negative reactance (the star equivalent of
                // unequal pairs); a negative resistance or a zero impedance is refused.
                if zk.norm() == 0.0 || zk.re < 0.0 {
                    return Err(cx.err(
                        rs[1].line,
                        format!("{TR} DATA line 2"),
                        format!(
                            "{what}: winding {} has the star impedance {zk} pu (from the pair \
                             impedances): a zero impedance or a negative resistance is not \
                             supported",
                            w + 1
                        ),
                    ));
                }
                branches.push(Branch {
                    from: bus_ids[w],
                    to: star,
                    r: zk.re,
                    x: zk.im,
                    b: 0.0,
                    ratio: tw,
                    angle_deg: t.ang[w],
                    in_service: true,
                });
                branch_lines.push(rs[2 + w].line);
            }
        }

        let (notes, set_points) =
            stored_controls(&cx, &mut buses, &index, &mut gens, &gen_meta, &gen_lines)?;
        for (b, a) in buses.iter_mut().zip(&acc) {
            b.pd += a.pd;
            b.qd += a.qd;
            b.pi += a.pi;
            b.qi += a.qi;
            b.gs += a.gs;
            b.bs += a.bs;
        }
        let src = SourceLines {
            file: source_name.to_string(),
            base_mva: 1,
            bus: bus_lines,
            gens: gen_lines,
            branch: branch_lines,
        };
        let network = Network::with_source(name, sbase, buses, branches, gens, src)?;
        Ok(RawCase {
            network,
            version: rev as u32,
            frequency_hz,
            machines,
            star_buses,
            skipped,
            notes,
            set_points,
        })
    }
}

/// A star branch or two-winding branch must have a non-negative resistance and a
/// non-zero impedance to be a [`Branch`].
fn check_z(cx: &Cx, r: &Rec, what: &str, z: Complex64) -> Result<(), GridError> {
    if z.re < 0.0 || z.norm() == 0.0 {
        return Err(cx.err(
            r.line,
            "TRANSFORMER DATA line 2 (R1-2, X1-2)".into(),
            format!("{what}: impedance {z} pu on the system base: the resistance must be ≥ 0 and the impedance non-zero"),
        ));
    }
    Ok(())
}

/// The fields of one transformer record that the conversion needs.
struct Transformer {
    ckt: String,
    cw: i64,
    cz: i64,
    stat: i64,
    /// Magnetizing admittance G + jB, pu on the system base.
    mag: Complex64,
    sbase: f64,
    windv: [f64; 3],
    nomv: [f64; 3],
    ang: [f64; 3],
}

impl Transformer {
    fn read(cx: &Cx, rs: &[Rec], sbase: f64, tables: bool) -> Result<Transformer, GridError> {
        const TR: &str = "TRANSFORMER";
        let r1 = &rs[0];
        let three = rs.len() == 5;
        let ckt = Cx::text(r1, 3, "1");
        let cw = cx.int(r1, TR, 4, "CW", 1)?;
        let cz = cx.int(r1, TR, 5, "CZ", 1)?;
        let cm = cx.int(r1, TR, 6, "CM", 1)?;
        let mag1 = cx.num(r1, TR, 7, "MAG1", 0.0)?;
        let mag2 = cx.num(r1, TR, 8, "MAG2", 0.0)?;
        let stat = cx.int(r1, TR, 11, "STAT", 1)?;
        for (i, name, v, ok) in [
            (4, "CW", cw, 1..=3),
            (5, "CZ", cz, 1..=3),
            (6, "CM", cm, 1..=2),
        ] {
            if !ok.contains(&v) {
                return Err(cx.err(
                    r1.line,
                    Cx::field_name(TR, i, name),
                    format!("code {v} is not one of {}–{}", ok.start(), ok.end()),
                ));
            }
        }
        let sbase12 = cx.num(&rs[1], TR, 2, "SBASE1-2", sbase)?;
        let mag = if cm == 1 {
            Complex64::new(mag1, mag2)
        } else {
            // No-load loss (W) and exciting current (pu on SBASE1-2 at NOMV1).
            if sbase12 <= 0.0 {
                return Err(cx.err(
                    rs[1].line,
                    "TRANSFORMER DATA line 2 field 3 (SBASE1-2)".into(),
                    format!("must be positive with CM = 2, got {sbase12}"),
                ));
            }
            let g = mag1 / (1e6 * sbase);
            let y = mag2.abs() * sbase12 / sbase;
            if y < g.abs() {
                return Err(cx.err(
                    r1.line,
                    Cx::field_name(TR, 8, "MAG2"),
                    format!("CM = 2: the exciting current {mag2} pu is smaller than the no-load loss {mag1} W implies"),
                ));
            }
            Complex64::new(g, -(y * y - g * g).sqrt())
        };
        let mut windv = [1.0; 3];
        let mut nomv = [0.0; 3];
        let mut ang = [0.0; 3];
        let nw = if three { 3 } else { 2 };
        for w in 0..nw {
            let r = &rs[2 + w];
            let line_name = |f: &str| format!("{TR} DATA line {} {f}", 3 + w);
            let wv = cx.num(r, TR, 0, "WINDV", if cw == 2 { 0.0 } else { 1.0 })?;
            windv[w] = wv;
            nomv[w] = cx.num(r, TR, 1, "NOMV", 0.0)?;
            if three || w == 0 {
                ang[w] = cx.num(r, TR, 2, "ANG", 0.0)?;
                let tab = cx.int(r, TR, 13, "TAB", 0)?;
                if tab != 0 && tables {
                    return Err(cx.err(
                        r.line,
                        line_name("field 14 (TAB)"),
                        format!("impedance correction table {tab} is not supported (set TAB = 0)"),
                    ));
                }
            }
        }
        Ok(Transformer {
            ckt,
            cw,
            cz,
            stat,
            mag,
            sbase,
            windv,
            nomv,
            ang,
        })
    }

    /// The off-nominal ratio of winding `w` (0-based), pu of its bus's base kV.
    fn ratio(&self, cx: &Cx, rs: &[Rec], w: usize, base_kv: f64) -> Result<f64, GridError> {
        let field = || format!("TRANSFORMER DATA line {} field 1 (WINDV{})", 3 + w, w + 1);
        let t = match self.cw {
            1 => self.windv[w],
            2 => {
                if base_kv <= 0.0 {
                    return Err(cx.err(
                        rs[2 + w].line,
                        field(),
                        "CW = 2 gives WINDV in kV, but the bus has no base kV".into(),
                    ));
                }
                self.windv[w] / base_kv
            }
            _ => {
                let nom = if self.nomv[w] > 0.0 {
                    self.nomv[w]
                } else {
                    base_kv
                };
                if base_kv <= 0.0 {
                    return Err(cx.err(
                        rs[2 + w].line,
                        field(),
                        "CW = 3 needs the bus's base kV".into(),
                    ));
                }
                self.windv[w] * nom / base_kv
            }
        };
        if !(t > 0.0 && t.is_finite()) {
            return Err(cx.err(
                rs[2 + w].line,
                field(),
                format!("the winding ratio must be positive, got {t}"),
            ));
        }
        Ok(t)
    }

    /// Pair impedance `p` (0: 1-2, 1: 2-3, 2: 3-1) on the system base.
    fn z_pair(
        &self,
        cx: &Cx,
        rs: &[Rec],
        p: usize,
        base_kv: &[f64],
    ) -> Result<Complex64, GridError> {
        const NAMES: [[&str; 3]; 3] = [
            ["R1-2", "X1-2", "SBASE1-2"],
            ["R2-3", "X2-3", "SBASE2-3"],
            ["R3-1", "X3-1", "SBASE3-1"],
        ];
        let r2 = &rs[1];
        let f = |i: usize| {
            format!(
                "TRANSFORMER DATA line 2 field {} ({})",
                3 * p + i + 1,
                NAMES[p][i]
            )
        };
        let get = |i: usize, default: f64| -> Result<f64, GridError> {
            match r2.fields.get(3 * p + i).map(String::as_str) {
                None | Some("") => Ok(default),
                Some(s) => s
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| {
                        cx.err(
                            r2.line,
                            f(i),
                            format!(
                                "{s:?} is not a finite number (record `{}`)",
                                excerpt(r2.text)
                            ),
                        )
                    }),
            }
        };
        let r = get(0, 0.0)?;
        let x = get(1, 0.0)?;
        let sb = get(2, self.sbase)?;
        if self.cz == 1 {
            return Ok(Complex64::new(r, x));
        }
        if sb <= 0.0 {
            return Err(cx.err(
                r2.line,
                f(2),
                format!("must be positive with CZ = {}, got {sb}", self.cz),
            ));
        }
        // The pair's windings: their nominal voltage must be the bus base.
        let (a, b) = [(0, 1), (1, 2), (2, 0)][p];
        for w in [a, b] {
            let nom = self.nomv[w];
            if nom > 0.0 && base_kv[w] > 0.0 && (nom / base_kv[w] - 1.0).abs() > 1e-6 {
                return Err(cx.err(
                    rs[2 + w].line,
                    format!("TRANSFORMER DATA line {} field 2 (NOMV{})", 3 + w, w + 1),
                    format!(
                        "CZ = {} with a winding nominal voltage {nom} kV that differs from the \
                         bus base {} kV is not supported",
                        self.cz, base_kv[w]
                    ),
                ));
            }
        }
        let (rw, xw) = if self.cz == 2 {
            (r, x)
        } else {
            // Load loss in W and |Z| in pu on the winding base.
            let rw = r / (1e6 * sb);
            if x.abs() < rw {
                return Err(cx.err(r2.line, f(1), format!("CZ = 3: |Z| = {x} pu is smaller than the resistance {rw} pu the load loss gives")));
            }
            (rw, (x * x - rw * rw).sqrt())
        };
        Ok(Complex64::new(rw, xw) * (self.sbase / sb))
    }
}
