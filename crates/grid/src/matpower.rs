//! MATPOWER case reader (format version 2, `.m` text).
//!
//! Reads the assignments `mpc.version`, `mpc.baseMVA`, `mpc.bus`, `mpc.gen` and
//! `mpc.branch` of a case function. Supported syntax: `%` comments, rows ended by `;` or
//! a newline, `...` continuations, spaces/tabs/commas between numbers, scientific
//! notation, `Inf`/`NaN` (only in columns the power flow does not read). Columns beyond
//! the ones the power flow reads are parsed as numbers and otherwise ignored; other
//! `mpc.*` fields (`gencost`, `areas`, cell arrays such as `bus_name`) are skipped.
//! Anything else that is not a plain `mpc.<field> = value` assignment is an error rather
//! than silently ignored code.
//!
//! Required columns: `mpc.bus` 1–10 (BUS_I … BASE_KV), `mpc.gen` 1–8 (GEN_BUS … GEN_STATUS),
//! `mpc.branch` 1–11 (F_BUS … BR_STATUS). All rows of one matrix must have the same number
//! of columns (as MATLAB requires).

use std::collections::HashMap;

use crate::network::SourceLines;
use crate::{Branch, Bus, BusType, Generator, GridError, Network};

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Word(String),
    Str(String),
    Eq,
    LBracket,
    RBracket,
    LBrace,
    RBrace,
    Semi,
    Comma,
    Newline,
}

#[derive(Debug, Clone)]
struct Token {
    tok: Tok,
    line: usize,
}

struct Ctx<'a> {
    file: &'a str,
}

impl Ctx<'_> {
    fn err(&self, line: usize, field: &str, message: impl Into<String>) -> GridError {
        GridError::Parse {
            file: self.file.to_string(),
            line,
            field: field.to_string(),
            message: message.into(),
        }
    }
}

fn is_delim(c: u8) -> bool {
    matches!(
        c,
        b' ' | b'\t'
            | b'\r'
            | b'\n'
            | b'%'
            | b'['
            | b']'
            | b'{'
            | b'}'
            | b';'
            | b','
            | b'='
            | b'\''
            | b'"'
    )
}

fn lex(text: &str, cx: &Ctx) -> Result<Vec<Token>, GridError> {
    let s = text.as_bytes();
    let mut toks = Vec::new();
    let mut line = 1usize;
    let mut i = 0usize;
    let push = |toks: &mut Vec<Token>, tok, line| toks.push(Token { tok, line });
    while i < s.len() {
        let c = s[i];
        match c {
            b'\n' => {
                push(&mut toks, Tok::Newline, line);
                line += 1;
                i += 1;
            }
            b' ' | b'\t' | b'\r' | 0x0c => i += 1,
            b'%' => {
                while i < s.len() && s[i] != b'\n' {
                    i += 1;
                }
            }
            b'.' if s[i..].starts_with(b"...") => {
                // Continuation: the rest of the line is a comment, the row goes on.
                while i < s.len() && s[i] != b'\n' {
                    i += 1;
                }
                if i < s.len() {
                    line += 1;
                    i += 1;
                }
            }
            b'\'' | b'"' => {
                let quote = c;
                let start_line = line;
                let mut val = String::new();
                i += 1;
                let mut start = i;
                loop {
                    if i >= s.len() || s[i] == b'\n' {
                        return Err(cx.err(start_line, "string", "unterminated string literal"));
                    }
                    if s[i] == quote {
                        val.push_str(&text[start..i]);
                        if i + 1 < s.len() && s[i + 1] == quote {
                            val.push(quote as char);
                            i += 2;
                            start = i;
                            continue;
                        }
                        i += 1;
                        break;
                    }
                    i += 1;
                }
                push(&mut toks, Tok::Str(val), line);
            }
            b'=' => {
                push(&mut toks, Tok::Eq, line);
                i += 1;
            }
            b'[' => {
                push(&mut toks, Tok::LBracket, line);
                i += 1;
            }
            b']' => {
                push(&mut toks, Tok::RBracket, line);
                i += 1;
            }
            b'{' => {
                push(&mut toks, Tok::LBrace, line);
                i += 1;
            }
            b'}' => {
                push(&mut toks, Tok::RBrace, line);
                i += 1;
            }
            b';' => {
                push(&mut toks, Tok::Semi, line);
                i += 1;
            }
            b',' => {
                push(&mut toks, Tok::Comma, line);
                i += 1;
            }
            _ => {
                let start = i;
                while i < s.len() && !is_delim(s[i]) && !s[i..].starts_with(b"...") {
                    i += 1;
                }
                push(&mut toks, Tok::Word(text[start..i].to_string()), line);
            }
        }
    }
    Ok(toks)
}

/// One cell of a numeric matrix: its text and line.
#[derive(Debug, Clone)]
struct Cell {
    text: String,
    line: usize,
}

#[derive(Debug, Clone)]
struct Matrix {
    rows: Vec<Vec<Cell>>,
}

#[derive(Debug, Clone)]
enum Value {
    Matrix(Matrix),
    Scalar(Cell),
    Str(String),
    Skipped,
}

/// The fields of `mpc` this reader uses.
const FIELDS: [&str; 5] = [
    "mpc.version",
    "mpc.baseMVA",
    "mpc.bus",
    "mpc.gen",
    "mpc.branch",
];

fn is_identifier(w: &str) -> bool {
    let mut chars = w.chars();
    chars.next().is_some_and(|c| c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.')
}

struct Parsed {
    name: Option<String>,
    values: HashMap<&'static str, (usize, Value)>,
}

fn parse_statements(toks: &[Token], cx: &Ctx) -> Result<Parsed, GridError> {
    let mut out = Parsed {
        name: None,
        values: HashMap::new(),
    };
    let mut p = 0usize;
    while p < toks.len() {
        let Token { tok, line } = &toks[p];
        let line = *line;
        match tok {
            Tok::Newline | Tok::Semi | Tok::Comma => {
                p += 1;
                continue;
            }
            Tok::Word(w) if w == "function" => {
                // `function mpc = name`: the case name is the word after `=`.
                let mut q = p + 1;
                let mut last_word = None;
                while q < toks.len() && toks[q].tok != Tok::Newline {
                    if let Tok::Word(w) = &toks[q].tok {
                        last_word = Some(w.clone());
                    }
                    q += 1;
                }
                out.name = last_word;
                p = q;
                continue;
            }
            Tok::Word(w) if w == "end" || w == "return" || w == "endfunction" => {
                p += 1;
                continue;
            }
            Tok::Word(lhs)
                if is_identifier(lhs)
                    && matches!(toks.get(p + 1), Some(Token { tok: Tok::Eq, .. })) =>
            {
                let wanted = FIELDS.iter().copied().find(|f| f == lhs);
                let field = lhs.clone();
                p += 2;
                let value;
                match toks.get(p).map(|t| &t.tok) {
                    Some(Tok::LBracket) => {
                        let open_line = toks[p].line;
                        p += 1;
                        let mut rows: Vec<Vec<Cell>> = Vec::new();
                        let mut row: Vec<Cell> = Vec::new();
                        loop {
                            let Some(t) = toks.get(p) else {
                                return Err(cx.err(
                                    open_line,
                                    &field,
                                    "unterminated matrix: `[` without a closing `]`",
                                ));
                            };
                            p += 1;
                            match &t.tok {
                                Tok::RBracket => break,
                                Tok::Semi | Tok::Newline if !row.is_empty() => {
                                    rows.push(std::mem::take(&mut row));
                                }
                                Tok::Semi | Tok::Newline | Tok::Comma => {}
                                Tok::Word(w) => row.push(Cell {
                                    text: w.clone(),
                                    line: t.line,
                                }),
                                other if wanted.is_some() => {
                                    return Err(cx.err(
                                        t.line,
                                        &field,
                                        format!(
                                            "unexpected {} in a numeric matrix",
                                            describe(other)
                                        ),
                                    ));
                                }
                                Tok::LBracket | Tok::LBrace => {
                                    // Nested brackets in a field we skip: find the end.
                                    p = skip_group(toks, p - 1, cx, &field)?;
                                }
                                _ => {}
                            }
                        }
                        if !row.is_empty() {
                            rows.push(row);
                        }
                        value = Value::Matrix(Matrix { rows });
                    }
                    Some(Tok::LBrace) => {
                        p = skip_group(toks, p, cx, &field)?;
                        value = Value::Skipped;
                    }
                    Some(Tok::Str(s)) => {
                        value = Value::Str(s.clone());
                        p += 1;
                    }
                    Some(Tok::Word(w)) => {
                        value = Value::Scalar(Cell {
                            text: w.clone(),
                            line: toks[p].line,
                        });
                        p += 1;
                    }
                    _ => {
                        return Err(cx.err(line, &field, "missing value after `=`"));
                    }
                }
                // The statement must end here.
                match toks.get(p).map(|t| &t.tok) {
                    None | Some(Tok::Semi) | Some(Tok::Newline) | Some(Tok::Comma) => {}
                    Some(other) => {
                        return Err(cx.err(
                            toks[p].line,
                            &field,
                            format!(
                                "unexpected {} after the value (only plain values and matrices \
                                 are supported)",
                                describe(other)
                            ),
                        ));
                    }
                }
                if let Some(name) = wanted {
                    if let Some((first, _)) = out.values.get(name) {
                        return Err(cx.err(
                            line,
                            name,
                            format!("assigned twice (first at line {first})"),
                        ));
                    }
                    out.values.insert(name, (line, value));
                }
            }
            other => {
                return Err(cx.err(
                    line,
                    "statement",
                    format!(
                        "unsupported statement starting with {}: a MATPOWER case file holds \
                         `mpc.<field> = value;` assignments",
                        describe(other)
                    ),
                ));
            }
        }
    }
    Ok(out)
}

/// Skip a bracketed group starting at `toks[p]` (`[` or `{`); return the index after it.
fn skip_group(toks: &[Token], p: usize, cx: &Ctx, field: &str) -> Result<usize, GridError> {
    let open_line = toks[p].line;
    let mut depth = 0i32;
    let mut q = p;
    while q < toks.len() {
        match toks[q].tok {
            Tok::LBracket | Tok::LBrace => depth += 1,
            Tok::RBracket | Tok::RBrace => {
                depth -= 1;
                if depth == 0 {
                    return Ok(q + 1);
                }
            }
            _ => {}
        }
        q += 1;
    }
    Err(cx.err(open_line, field, "unterminated `[` or `{`"))
}

fn describe(t: &Tok) -> String {
    match t {
        Tok::Word(w) => format!("`{w}`"),
        Tok::Str(s) => format!("text '{s}'"),
        Tok::Eq => "`=`".into(),
        Tok::LBracket => "`[`".into(),
        Tok::RBracket => "`]`".into(),
        Tok::LBrace => "`{`".into(),
        Tok::RBrace => "`}`".into(),
        Tok::Semi => "`;`".into(),
        Tok::Comma => "`,`".into(),
        Tok::Newline => "end of line".into(),
    }
}

const BUS_COLS: [&str; 13] = [
    "BUS_I", "BUS_TYPE", "PD", "QD", "GS", "BS", "BUS_AREA", "VM", "VA", "BASE_KV", "ZONE", "VMAX",
    "VMIN",
];
const GEN_COLS: [&str; 10] = [
    "GEN_BUS",
    "PG",
    "QG",
    "QMAX",
    "QMIN",
    "VG",
    "MBASE",
    "GEN_STATUS",
    "PMAX",
    "PMIN",
];
const BRANCH_COLS: [&str; 13] = [
    "F_BUS",
    "T_BUS",
    "BR_R",
    "BR_X",
    "BR_B",
    "RATE_A",
    "RATE_B",
    "RATE_C",
    "TAP",
    "SHIFT",
    "BR_STATUS",
    "ANGMIN",
    "ANGMAX",
];

fn col_name(matrix: &str, names: &[&str], c: usize) -> String {
    match names.get(c) {
        Some(n) => format!("{matrix} column {} ({n})", c + 1),
        None => format!("{matrix} column {}", c + 1),
    }
}

/// A numeric matrix with every cell parsed, rows of equal length.
struct Numeric {
    rows: Vec<(usize, Vec<f64>)>,
}

fn numeric(
    cx: &Ctx,
    name: &str,
    names: &[&str],
    required: usize,
    stmt_line: usize,
    value: Value,
) -> Result<Numeric, GridError> {
    let Value::Matrix(m) = value else {
        return Err(cx.err(stmt_line, name, "must be a matrix `[ … ]`"));
    };
    let mut rows = Vec::with_capacity(m.rows.len());
    let mut width = None;
    for cells in m.rows {
        let line = cells[0].line;
        match width {
            None => width = Some((cells.len(), line)),
            Some((w, first)) if w != cells.len() => {
                return Err(cx.err(
                    line,
                    name,
                    format!(
                        "malformed row: {} columns, but the row at line {first} has {w} (all \
                         rows of a matrix must have the same number of columns)",
                        cells.len()
                    ),
                ));
            }
            _ => {}
        }
        if cells.len() < required {
            return Err(cx.err(
                line,
                name,
                format!(
                    "malformed row: {} columns, at least {required} are required ({} … {})",
                    cells.len(),
                    names[0],
                    names[required - 1]
                ),
            ));
        }
        let mut vals = Vec::with_capacity(cells.len());
        for (c, cell) in cells.iter().enumerate() {
            let v: f64 = cell.text.parse().map_err(|_| {
                cx.err(
                    cell.line,
                    &col_name(name, names, c),
                    format!("`{}` is not a number", cell.text),
                )
            })?;
            vals.push(v);
        }
        rows.push((line, vals));
    }
    Ok(Numeric { rows })
}

fn bus_number(cx: &Ctx, line: usize, field: &str, v: f64) -> Result<u32, GridError> {
    if v.is_finite() && v >= 1.0 && v <= f64::from(u32::MAX) && v.fract() == 0.0 {
        Ok(v as u32)
    } else {
        Err(cx.err(
            line,
            field,
            format!("bus number must be a positive integer, got {v}"),
        ))
    }
}

fn status(cx: &Ctx, line: usize, field: &str, v: f64) -> Result<bool, GridError> {
    if v == 1.0 {
        Ok(true)
    } else if v == 0.0 {
        Ok(false)
    } else {
        Err(cx.err(
            line,
            field,
            format!("status must be 1 (in service) or 0 (out of service), got {v}"),
        ))
    }
}

pub(crate) fn parse(text: &str, source_name: &str) -> Result<Network, GridError> {
    let cx = Ctx { file: source_name };
    let toks = lex(text, &cx)?;
    let mut parsed = parse_statements(&toks, &cx)?;
    if parsed.values.is_empty() {
        return Err(cx.err(
            0,
            "mpc",
            if toks.iter().all(|t| t.tok == Tok::Newline) {
                "empty file: no MATPOWER case data (mpc.baseMVA, mpc.bus, mpc.gen, mpc.branch)"
            } else {
                "no MATPOWER case data found (mpc.baseMVA, mpc.bus, mpc.gen, mpc.branch; \
                 MATPOWER case format version 2 is required)"
            },
        ));
    }
    if let Some((line, v)) = parsed.values.remove("mpc.version") {
        let ver = match v {
            Value::Str(s) => s,
            Value::Scalar(c) => c.text,
            _ => String::from("?"),
        };
        if ver.trim() != "2" {
            return Err(cx.err(
                line,
                "mpc.version",
                format!("case format version '{ver}' is not supported (version '2' is)"),
            ));
        }
    }
    let mut take = |name: &'static str| {
        parsed.values.remove(name).ok_or_else(|| {
            cx.err(
                0,
                name,
                format!("missing: the case file has no `{name} = …` assignment"),
            )
        })
    };
    let (base_line, base) = take("mpc.baseMVA")?;
    let (bus_line, bus_v) = take("mpc.bus")?;
    let (gen_line, gen_v) = take("mpc.gen")?;
    let (branch_line, branch_v) = take("mpc.branch")?;

    let base_mva = match base {
        Value::Scalar(c) => c.text.parse::<f64>().map_err(|_| {
            cx.err(
                c.line,
                "mpc.baseMVA",
                format!("`{}` is not a number", c.text),
            )
        })?,
        _ => return Err(cx.err(base_line, "mpc.baseMVA", "must be a number")),
    };

    let mut src = SourceLines {
        file: source_name.to_string(),
        base_mva: base_line,
        ..SourceLines::default()
    };

    let bus_m = numeric(&cx, "mpc.bus", &BUS_COLS, 10, bus_line, bus_v)?;
    let mut buses = Vec::with_capacity(bus_m.rows.len());
    for (line, r) in bus_m.rows {
        let id = bus_number(&cx, line, &col_name("mpc.bus", &BUS_COLS, 0), r[0])?;
        let kind = match r[1] {
            1.0 => BusType::Pq,
            2.0 => BusType::Pv,
            3.0 => BusType::Slack,
            4.0 => {
                return Err(cx.err(
                    line,
                    &col_name("mpc.bus", &BUS_COLS, 1),
                    format!(
                        "bus {id}: type 4 (isolated bus) is not supported; remove the bus \
                         (and its branches and generators) from the case"
                    ),
                ));
            }
            v => {
                return Err(cx.err(
                    line,
                    &col_name("mpc.bus", &BUS_COLS, 1),
                    format!("bus {id}: type must be 1 (PQ), 2 (PV) or 3 (slack), got {v}"),
                ));
            }
        };
        buses.push(Bus {
            id,
            kind,
            pd: r[2],
            qd: r[3],
            pi: 0.0,
            qi: 0.0,
            gs: r[4],
            bs: r[5],
            vm: r[7],
            va_deg: r[8],
            base_kv: r[9],
        });
        src.bus.push(line);
    }

    let gen_m = numeric(&cx, "mpc.gen", &GEN_COLS, 8, gen_line, gen_v)?;
    let mut gens = Vec::with_capacity(gen_m.rows.len());
    for (line, r) in gen_m.rows {
        let bus = bus_number(&cx, line, &col_name("mpc.gen", &GEN_COLS, 0), r[0])?;
        let in_service = status(&cx, line, &col_name("mpc.gen", &GEN_COLS, 7), r[7])?;
        gens.push(Generator {
            bus,
            pg: r[1],
            qg: r[2],
            vg: r[5],
            in_service,
            mbase: r[6],
        });
        src.gens.push(line);
    }

    let br_m = numeric(&cx, "mpc.branch", &BRANCH_COLS, 11, branch_line, branch_v)?;
    let mut branches = Vec::with_capacity(br_m.rows.len());
    for (line, r) in br_m.rows {
        let from = bus_number(&cx, line, &col_name("mpc.branch", &BRANCH_COLS, 0), r[0])?;
        let to = bus_number(&cx, line, &col_name("mpc.branch", &BRANCH_COLS, 1), r[1])?;
        let in_service = status(&cx, line, &col_name("mpc.branch", &BRANCH_COLS, 10), r[10])?;
        branches.push(Branch {
            from,
            to,
            r: r[2],
            x: r[3],
            b: r[4],
            ratio: if r[8] == 0.0 { 1.0 } else { r[8] },
            angle_deg: r[9],
            in_service,
        });
        src.branch.push(line);
    }

    let name = parsed.name.unwrap_or_else(|| {
        std::path::Path::new(source_name).file_stem().map_or_else(
            || source_name.to_string(),
            |s| s.to_string_lossy().into_owned(),
        )
    });
    Network::with_source(name, base_mva, buses, branches, gens, src)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lexer_handles_comments_strings_and_continuations() {
        let cx = Ctx { file: "t" };
        let toks = lex("a = 'it''s' % c [\nb = [1 2 ...  junk\n 3];", &cx).unwrap();
        let kinds: Vec<Tok> = toks.into_iter().map(|t| t.tok).collect();
        assert_eq!(
            kinds,
            vec![
                Tok::Word("a".into()),
                Tok::Eq,
                Tok::Str("it's".into()),
                Tok::Newline,
                Tok::Word("b".into()),
                Tok::Eq,
                Tok::LBracket,
                Tok::Word("1".into()),
                Tok::Word("2".into()),
                Tok::Word("3".into()),
                Tok::RBracket,
                Tok::Semi,
            ]
        );
    }
}
