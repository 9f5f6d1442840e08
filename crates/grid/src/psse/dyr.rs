//! PSS/E DYR reader: every record, typed by the model schemas excite knows.
//!
//! A record is `IBUS 'MODEL' ID value value … /`: fields separated by commas or blanks,
//! continued over as many lines as it needs and ended by a `/` (anything after it on the
//! line is a comment; a line that starts with `/`, `//` or `@` outside a record is a
//! comment line). Values are numbers; for a model in [`SCHEMAS`] their count must match
//! the schema, and each value gets its PSS/E name (ICONs first, then CONs, in the DYR's
//! order). A record of another model keeps its values with positional names `V1, V2, …`,
//! so that [`check_models`] can list it; nothing is dropped.

use std::collections::BTreeMap;
use std::path::Path;

use super::{excerpt, split_fields};
use crate::GridError;

/// What a dynamic model drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ModelKind {
    Machine,
    Exciter,
    Governor,
    Stabilizer,
}

/// A model's DYR record layout: its values' PSS/E names, in order, and — for a model that
/// a substitution may put in place of another — typical values for them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelSchema {
    pub name: &'static str,
    pub kind: ModelKind,
    pub params: &'static [&'static str],
    /// Typical values (the PSS/E model library's example data), used only when a
    /// substitution replaces a model whose parameters do not carry over.
    pub typical: Option<&'static [f64]>,
}

const DC_EXCITER: &[&str] = &[
    "TR", "KA", "TA", "TB", "TC", "VRMAX", "VRMIN", "KE", "TE", "KF", "TF1", "SWITCH", "E1",
    "SE(E1)", "E2", "SE(E2)",
];
const ROUND_ROTOR: &[&str] = &[
    "T'do", "T''do", "T'qo", "T''qo", "H", "D", "Xd", "Xq", "X'd", "X'q", "X''d", "Xl", "S(1.0)",
    "S(1.2)",
];
const SALIENT_POLE: &[&str] = &[
    "T'do", "T''do", "T''qo", "H", "D", "Xd", "Xq", "X'd", "X''d", "Xl", "S(1.0)", "S(1.2)",
];

/// The models whose DYR layout excite knows (the issue's machine, exciter, governor and
/// stabilizer set). Names and order follow the PSS/E model library.
pub const SCHEMAS: &[ModelSchema] = &[
    ModelSchema {
        name: "GENCLS",
        kind: ModelKind::Machine,
        params: &["H", "D"],
        typical: None,
    },
    ModelSchema {
        name: "GENROU",
        kind: ModelKind::Machine,
        params: ROUND_ROTOR,
        typical: None,
    },
    ModelSchema {
        name: "GENROE",
        kind: ModelKind::Machine,
        params: ROUND_ROTOR,
        typical: None,
    },
    ModelSchema {
        name: "GENSAL",
        kind: ModelKind::Machine,
        params: SALIENT_POLE,
        typical: None,
    },
    ModelSchema {
        name: "GENSAE",
        kind: ModelKind::Machine,
        params: SALIENT_POLE,
        typical: None,
    },
    ModelSchema {
        name: "SEXS",
        kind: ModelKind::Exciter,
        params: &["TA/TB", "TB", "K", "TE", "EMIN", "EMAX"],
        typical: Some(&[0.1, 10.0, 100.0, 0.1, 0.0, 3.0]),
    },
    ModelSchema {
        name: "IEEEX1",
        kind: ModelKind::Exciter,
        params: DC_EXCITER,
        typical: None,
    },
    ModelSchema {
        name: "EXDC2",
        kind: ModelKind::Exciter,
        params: DC_EXCITER,
        typical: None,
    },
    ModelSchema {
        name: "ESDC1A",
        kind: ModelKind::Exciter,
        params: DC_EXCITER,
        typical: None,
    },
    ModelSchema {
        name: "ESDC2A",
        kind: ModelKind::Exciter,
        params: DC_EXCITER,
        typical: None,
    },
    ModelSchema {
        name: "IEEET1",
        kind: ModelKind::Exciter,
        params: &[
            "TR", "KA", "TA", "VRMAX", "VRMIN", "KE", "TE", "KF", "TF", "SWITCH", "E1", "SE(E1)",
            "E2", "SE(E2)",
        ],
        typical: None,
    },
    ModelSchema {
        name: "EXST1",
        kind: ModelKind::Exciter,
        params: &[
            "TR", "VIMAX", "VIMIN", "TC", "TB", "KA", "TA", "VRMAX", "VRMIN", "KC", "KF", "TF",
        ],
        typical: None,
    },
    ModelSchema {
        name: "ESST1A",
        kind: ModelKind::Exciter,
        params: &[
            "UEL", "VOS", "TR", "VIMAX", "VIMIN", "TC", "TB", "TC1", "TB1", "KA", "TA", "VAMAX",
            "VAMIN", "VRMAX", "VRMIN", "KC", "KF", "TF", "KLR", "ILR",
        ],
        typical: None,
    },
    ModelSchema {
        name: "ESST3A",
        kind: ModelKind::Exciter,
        params: &[
            "TR", "VIMAX", "VIMIN", "KM", "TC", "TB", "KA", "TA", "VRMAX", "VRMIN", "KG", "KP",
            "KI", "VBMAX", "KC", "XL", "VGMAX", "THETAP", "TM", "VMMAX", "VMMIN",
        ],
        typical: None,
    },
    ModelSchema {
        name: "TGOV1",
        kind: ModelKind::Governor,
        params: &["R", "T1", "VMAX", "VMIN", "T2", "T3", "Dt"],
        typical: Some(&[0.05, 0.5, 1.0, 0.0, 3.0, 10.0, 0.0]),
    },
    ModelSchema {
        name: "IEEEG1",
        kind: ModelKind::Governor,
        params: &[
            "JBUS", "M", "K", "T1", "T2", "T3", "Uo", "Uc", "PMAX", "PMIN", "T4", "K1", "K2", "T5",
            "K3", "K4", "T6", "K5", "K6", "T7", "K7", "K8",
        ],
        typical: None,
    },
    ModelSchema {
        name: "HYGOV",
        kind: ModelKind::Governor,
        params: &[
            "R", "r", "Tr", "Tf", "Tg", "VELM", "GMAX", "GMIN", "TW", "At", "Dturb", "qNL",
        ],
        typical: None,
    },
    ModelSchema {
        name: "GAST",
        kind: ModelKind::Governor,
        params: &["R", "T1", "T2", "T3", "AT", "KT", "VMAX", "VMIN", "Dturb"],
        typical: None,
    },
    ModelSchema {
        name: "IEEEST",
        kind: ModelKind::Stabilizer,
        params: &[
            "ICS", "IB", "A1", "A2", "A3", "A4", "A5", "A6", "T1", "T2", "T3", "T4", "T5", "T6",
            "KS", "LSMAX", "LSMIN", "VCU", "VCL",
        ],
        typical: None,
    },
    ModelSchema {
        name: "ST2CUT",
        kind: ModelKind::Stabilizer,
        params: &[
            "ICS1", "IB1", "ICS2", "IB2", "K1", "K2", "T1", "T2", "T3", "T4", "T5", "T6", "T7",
            "T8", "T9", "T10", "LSMAX", "LSMIN", "VCU", "VCL",
        ],
        typical: None,
    },
];

/// The schema of a model by its DYR name (case-insensitive).
pub fn model_schema(name: &str) -> Option<&'static ModelSchema> {
    SCHEMAS.iter().find(|s| s.name.eq_ignore_ascii_case(name))
}

/// One value of a DYR record with its PSS/E name.
#[derive(Debug, Clone, PartialEq)]
pub struct DyrParam {
    pub name: String,
    pub value: f64,
}

/// One DYR record.
#[derive(Debug, Clone, PartialEq)]
pub struct DyrRecord {
    /// Model name, upper case, blanks trimmed (e.g. `GENROU`).
    pub model: String,
    /// Bus number (IBUS; for the few models keyed by area, zone or owner, that number);
    /// `None` when the first field is not a number (e.g. ANDES's `Line 'Toggle' …`
    /// event records, which are not PSS/E data: [`DyrRecord::key`] keeps the text).
    pub bus: Option<u32>,
    /// The first field as written.
    pub key: String,
    /// Machine (or device) identifier, blanks trimmed.
    pub id: String,
    /// The values with their names (schema names, or `V1, V2, …`).
    pub params: Vec<DyrParam>,
    /// Line where the record starts.
    pub line: usize,
}

impl DyrRecord {
    /// A value by its PSS/E name (case-sensitive, as in the schema).
    pub fn param(&self, name: &str) -> Option<f64> {
        self.params.iter().find(|p| p.name == name).map(|p| p.value)
    }

    /// The machine this record belongs to, `G<bus>-<id>` (`<key>-<id>` without a bus).
    pub fn machine(&self) -> String {
        match self.bus {
            Some(b) => super::machine_name(b, &self.id),
            None => format!("{}-{}", self.key, self.id.trim()),
        }
    }
}

fn perr(file: &str, line: usize, field: String, message: String) -> GridError {
    GridError::Parse {
        file: file.to_string(),
        line,
        field,
        message,
    }
}

/// Read a DYR file.
pub fn read_dyr(path: &Path) -> Result<Vec<DyrRecord>, GridError> {
    let text = super::read_text(path)?;
    parse_dyr(&text, &path.display().to_string())
}

/// Parse DYR text; `source_name` names it in error messages.
pub fn parse_dyr(text: &str, source_name: &str) -> Result<Vec<DyrRecord>, GridError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    if let Some(line) = crate::lone_cr_line(text) {
        return Err(perr(
            source_name,
            line,
            "line end".into(),
            "a carriage return (CR) alone ends this line: save the DYR file with LF or CR LF \
             line ends"
                .into(),
        ));
    }
    let mut records = Vec::new();
    let mut tokens: Vec<String> = Vec::new();
    let mut start = 0usize;
    let mut start_text = String::new();
    for (k, line) in text.lines().enumerate() {
        let n = k + 1;
        let t = line.trim_start();
        if tokens.is_empty() && (t.starts_with('/') || t.starts_with('@')) {
            continue;
        }
        let (fields, slash) = split_fields(line);
        if tokens.is_empty() && !fields.is_empty() {
            start = n;
            start_text = line.to_string();
        }
        tokens.extend(fields);
        if slash && !tokens.is_empty() {
            records.push(record(&tokens, start, &start_text, source_name)?);
            tokens.clear();
        }
    }
    if !tokens.is_empty() {
        return Err(perr(
            source_name,
            start,
            "record end".into(),
            format!(
                "the record starting here (`{}`) has no terminating `/`",
                excerpt(&start_text)
            ),
        ));
    }
    Ok(records)
}

/// Type one record's tokens.
fn record(tokens: &[String], line: usize, text: &str, file: &str) -> Result<DyrRecord, GridError> {
    let at = |what: &str| format!("DYR record `{}`: {what}", excerpt(text));
    if tokens.len() < 2 {
        return Err(perr(
            file,
            line,
            "MODEL".into(),
            at("needs a bus number and a model name"),
        ));
    }
    let bus_tok = &tokens[0];
    let bus = match bus_tok.parse::<f64>() {
        Err(_) => None,
        Ok(v) if v.fract() == 0.0 && v >= 0.0 && v < (u32::MAX / 2) as f64 => Some(v as u32),
        Ok(_) => {
            return Err(perr(
                file,
                line,
                "IBUS".into(),
                at(&format!(
                    "bus number {bus_tok:?} is not a non-negative integer"
                )),
            ));
        }
    };
    let model = tokens[1].trim().to_ascii_uppercase();
    if model.is_empty() || model.parse::<f64>().is_ok() {
        return Err(perr(
            file,
            line,
            "MODEL".into(),
            at(&format!("{:?} is not a model name", tokens[1])),
        ));
    }
    let id = tokens
        .get(2)
        .map(|s| s.trim().to_string())
        .unwrap_or_default();
    let values = tokens.get(3..).unwrap_or(&[]);
    let schema = model_schema(&model);
    let mut params = Vec::with_capacity(values.len());
    for (i, v) in values.iter().enumerate() {
        let name = match schema {
            Some(s) => s
                .params
                .get(i)
                .map_or_else(|| format!("V{}", i + 1), |n| n.to_string()),
            None => format!("V{}", i + 1),
        };
        let value = v
            .parse::<f64>()
            .ok()
            .filter(|x| x.is_finite())
            .ok_or_else(|| {
                perr(
                    file,
                    line,
                    format!("{model} value {} ({name})", i + 1),
                    at(&format!("{v:?} is not a finite number")),
                )
            })?;
        params.push(DyrParam { name, value });
    }
    if let Some(s) = schema
        && values.len() != s.params.len()
    {
        return Err(perr(
            file,
            line,
            format!("{model} values"),
            at(&format!(
                "{} has {} values ({}), the record gives {}",
                s.name,
                s.params.len(),
                s.params.join(", "),
                values.len()
            )),
        ));
    }
    Ok(DyrRecord {
        model,
        bus,
        key: bus_tok.clone(),
        id,
        params,
        line,
    })
}

/// One substitution: records of model `from` become model `to`, or are dropped (`None`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Substitution {
    pub from: String,
    pub to: Option<String>,
}

/// A substitution policy, e.g. `GGOV1=TGOV1,REECB1=none` (model names case-insensitive).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Substitutions(pub Vec<Substitution>);

impl Substitutions {
    /// Parse `FROM=TO,FROM=none,…`; an empty string is no substitution.
    pub fn parse(spec: &str) -> Result<Substitutions, GridError> {
        let bad = |item: &str, message: String| GridError::InvalidArgument {
            field: "substitution".into(),
            value: item.to_string(),
            message,
        };
        let mut out: Vec<Substitution> = Vec::new();
        for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let Some((from, to)) = item.split_once('=') else {
                return Err(bad(
                    item,
                    "expected FROM=TO (or FROM=none to drop the records)".into(),
                ));
            };
            let from = from.trim().to_ascii_uppercase();
            let to = to.trim().to_ascii_uppercase();
            if from.is_empty() || to.is_empty() {
                return Err(bad(item, "both model names are needed".into()));
            }
            if out.iter().any(|s| s.from == from) {
                return Err(bad(item, format!("{from} is substituted twice")));
            }
            let to = (to != "NONE").then_some(to);
            if let Some(t) = &to {
                if *t == from {
                    return Err(bad(item, "a model cannot replace itself".into()));
                }
                let Some(ts) = model_schema(t) else {
                    return Err(bad(item, format!("{t} is not a model excite knows")));
                };
                let carries = model_schema(&from).is_some_and(|fs| fs.params == ts.params);
                if !carries && ts.typical.is_none() {
                    return Err(bad(
                        item,
                        format!(
                            "{from}'s parameters do not carry over to {t}, and {t} has no typical \
                             values to stand in"
                        ),
                    ));
                }
                if let Some(fs) = model_schema(&from)
                    && fs.kind != ts.kind
                {
                    return Err(bad(
                        item,
                        format!("{from} is a {:?}, {t} a {:?}", fs.kind, ts.kind),
                    ));
                }
            }
            out.push(Substitution { from, to });
        }
        Ok(Substitutions(out))
    }
}

/// Apply `substitutions` and check that every remaining record's model is in `supported`.
///
/// Returns the records to use and one warning per record a substitution changed (its
/// line, bus, machine, and the values it now has). Every unsupported model left is
/// refused in one error: each model with its count of records and their lines.
pub fn check_models(
    records: &[DyrRecord],
    supported: &[&str],
    substitutions: &Substitutions,
    source_name: &str,
) -> Result<(Vec<DyrRecord>, Vec<String>), GridError> {
    let subs: BTreeMap<&str, &Option<String>> = substitutions
        .0
        .iter()
        .map(|s| (s.from.as_str(), &s.to))
        .collect();
    let mut out = Vec::with_capacity(records.len());
    let mut warnings = Vec::new();
    let mut missing: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for r in records {
        let r_out = match subs.get(r.model.as_str()) {
            Some(None) => {
                warnings.push(format!(
                    "{source_name}:{}: {} of machine {} dropped (substitution {}=none)",
                    r.line,
                    r.model,
                    r.machine(),
                    r.model
                ));
                continue;
            }
            Some(Some(to)) => {
                let ts = model_schema(to).expect("checked by Substitutions::parse");
                let carries = model_schema(&r.model).is_some_and(|fs| fs.params == ts.params);
                let params: Vec<DyrParam> = if carries {
                    r.params.clone()
                } else {
                    ts.params
                        .iter()
                        .zip(ts.typical.expect("checked by Substitutions::parse"))
                        .map(|(n, &v)| DyrParam {
                            name: n.to_string(),
                            value: v,
                        })
                        .collect()
                };
                let list: Vec<String> = params
                    .iter()
                    .map(|p| format!("{} = {}", p.name, p.value))
                    .collect();
                warnings.push(format!(
                    "{source_name}:{}: {} of machine {} replaced by {} ({} its values: {})",
                    r.line,
                    r.model,
                    r.machine(),
                    ts.name,
                    if carries {
                        "keeping"
                    } else {
                        "typical values, not"
                    },
                    list.join(", ")
                ));
                DyrRecord {
                    model: ts.name.to_string(),
                    params,
                    ..r.clone()
                }
            }
            None => r.clone(),
        };
        if !supported
            .iter()
            .any(|m| m.eq_ignore_ascii_case(&r_out.model))
        {
            missing.entry(&r.model).or_default().push(r.line);
            continue;
        }
        out.push(r_out);
    }
    if !missing.is_empty() {
        let parts: Vec<String> = missing
            .iter()
            .map(|(m, lines)| {
                let shown: Vec<String> = lines.iter().take(10).map(usize::to_string).collect();
                let more = if lines.len() > 10 {
                    format!(", … ({} in all)", lines.len())
                } else {
                    String::new()
                };
                format!(
                    "{m} ({} record{}, line{} {}{more})",
                    lines.len(),
                    if lines.len() == 1 { "" } else { "s" },
                    if lines.len() == 1 { "" } else { "s" },
                    shown.join(", ")
                )
            })
            .collect();
        return Err(GridError::Parse {
            file: source_name.to_string(),
            line: 0,
            field: "DYR models".into(),
            message: format!(
                "unsupported dynamic model(s): {}; excite supports {}; substitute them (FROM=TO) \
                 or drop them (FROM=none)",
                parts.join("; "),
                supported.join(", ")
            ),
        });
    }
    Ok((out, warnings))
}
