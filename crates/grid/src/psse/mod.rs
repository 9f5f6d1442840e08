//! PSS/E RAW (power flow) and DYR (dynamics) readers.
//!
//! - [`RawCase::from_str`] / [`RawCase::from_file`]: a RAW file of version 32 or 33 as an
//!   excite [`Network`](crate::Network) (MATPOWER units: MW, MVAr, pu on the system base,
//!   degrees) with the machine data a dynamic model needs ([`RawMachine`]: MBASE, ZSORCE),
//!   the internal star buses of three-winding transformers ([`StarBus`]) and every record
//!   that was not turned into network data ([`Skipped`], each with its line and reason).
//! - [`parse_dyr`] / [`read_dyr`]: every record of a DYR file ([`DyrRecord`]: model, bus,
//!   machine id, parameters with their PSS/E names, source line); [`check_models`]
//!   refuses, in one error, every record whose model excite does not support (model,
//!   count and lines), after applying a [`Substitutions`] policy that warns once per
//!   record it changes.
//!
//! Why not the `powerio` crate (MIT/Apache, reads RAW and DYR; 0.11.7 evaluated): its
//! PSS/E module alone is 13 k lines inside a 137 k-line crate with 76 dependencies, its
//! RAW errors carry no line number ("field 3 \"x\" is not a finite number"), it repairs
//! data with warnings (e.g. RMPCT read as 100, dropped control pointers) where excite
//! refuses, and its DYR records are untyped string tokens with no model schema, so the
//! parameter names, the PSS/E-to-excite conversion (star buses, CW/CZ/CM codes, ZIP loads)
//! and the error policy would have to be written here anyway.

mod dyr;
mod raw;

pub use dyr::{
    DyrParam, DyrRecord, ModelKind, ModelSchema, Substitution, Substitutions, check_models,
    model_schema, parse_dyr, read_dyr,
};
pub use raw::{RawCase, RawMachine, Skipped, StarBus};

/// The PSS/E machine name excite uses: `G<bus>-<id>` (the RAW's bus number and machine
/// id, the id's blanks trimmed).
pub fn machine_name(bus: u32, id: &str) -> String {
    format!("G{bus}-{}", id.trim())
}

/// A file's text; bytes that are not UTF-8 are read as Latin-1 (PSS/E writes Latin-1
/// names).
pub(crate) fn read_text(path: &std::path::Path) -> Result<String, crate::GridError> {
    let bytes = std::fs::read(path).map_err(|e| crate::GridError::Io {
        file: path.display().to_string(),
        message: e.to_string(),
    })?;
    Ok(match String::from_utf8(bytes) {
        Ok(s) => s,
        Err(e) => e.into_bytes().iter().map(|&b| b as char).collect(),
    })
}

/// Split one RAW or DYR line into fields: separated by commas or blanks (two commas
/// with nothing between them give an empty field), single-quoted strings kept whole
/// (quotes removed, inner blanks trimmed), and everything after a `/` outside quotes
/// dropped (a comment). Returns the fields and whether a `/` ended the data.
pub(crate) fn split_fields(line: &str) -> (Vec<String>, bool) {
    let mut fields = Vec::new();
    let mut chars = line.char_indices().peekable();
    // true once a separator comma has been seen with no field since the last one.
    let mut pending_empty = false;
    let mut have_field = false;
    let mut slash = false;
    while let Some(&(i, c)) = chars.peek() {
        match c {
            c if c.is_whitespace() => {
                chars.next();
            }
            ',' => {
                chars.next();
                if pending_empty || !have_field {
                    fields.push(String::new());
                }
                pending_empty = true;
                have_field = true;
            }
            '/' => {
                slash = true;
                break;
            }
            '\'' | '"' => {
                chars.next();
                let start = i + 1;
                let mut end = line.len();
                for (j, d) in chars.by_ref() {
                    if d == c {
                        end = j;
                        break;
                    }
                }
                fields.push(line[start..end.max(start)].trim().to_string());
                pending_empty = false;
                have_field = true;
            }
            _ => {
                let start = i;
                let mut end = line.len();
                while let Some(&(j, d)) = chars.peek() {
                    if d.is_whitespace() || d == ',' || d == '/' || d == '\'' || d == '"' {
                        end = j;
                        break;
                    }
                    chars.next();
                }
                fields.push(line[start..end].to_string());
                pending_empty = false;
                have_field = true;
            }
        }
    }
    (fields, slash)
}

/// A record's text for an error message, shortened to about 80 characters.
pub(crate) fn excerpt(line: &str) -> String {
    let t = line.trim();
    match t.char_indices().nth(80) {
        Some((i, _)) => format!("{} …", &t[..i]),
        None => t.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::split_fields;

    #[test]
    fn fields_split_on_commas_blanks_quotes_and_comments() {
        let (f, slash) = split_fields("1,'BUS 1   ', 20.0,,2  3 / comment, 'x'");
        assert_eq!(f, vec!["1", "BUS 1", "20.0", "", "2", "3"]);
        assert!(slash);
        let (f, slash) = split_fields(" 0.5 'GENROU' 1 2.0E-01");
        assert_eq!(f, vec!["0.5", "GENROU", "1", "2.0E-01"]);
        assert!(!slash);
        let (f, _) = split_fields(",1,");
        assert_eq!(f, vec!["", "1"]);
        let (f, _) = split_fields("'a/b' / c");
        assert_eq!(f, vec!["a/b"]);
    }
}
