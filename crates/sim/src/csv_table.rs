//! The one reader of the project's CSV tables (machine table, controls table): `#`
//! comment lines and blank lines skipped, a UTF-8 byte-order mark skipped, a header
//! naming every expected column exactly once (in any order, no other), then rows with as
//! many fields as the header. Fields are trimmed; no quoting (no field holds a comma): a
//! field in double quotes is refused with its line and column, not read with its quotes.
//! Errors are [`SimError::MachineTable`] with the file, the 1-based line, the column and
//! the value.

use crate::SimError;

/// The text of the table file `path` (`what` names it in the error: `the controls table`).
pub(crate) fn read_file(path: &std::path::Path, what: &str) -> Result<String, SimError> {
    std::fs::read_to_string(path).map_err(|e| SimError::MachineMatch {
        file: path.display().to_string(),
        reason: format!("cannot read {what}: {e}"),
    })
}

/// A table error at `line` of `file`.
pub(crate) fn table_err(
    file: &str,
    line: usize,
    field: &str,
    value: &str,
    reason: String,
) -> SimError {
    SimError::MachineTable {
        file: file.to_string(),
        line,
        field: field.to_string(),
        value: value.to_string(),
        reason,
    }
}

/// A parsed table: the header's line, and per data row its line and fields in the order
/// of the expected columns.
pub(crate) struct CsvTable<'a> {
    pub header_line: usize,
    pub rows: Vec<(usize, Vec<&'a str>)>,
    /// Per expected column: whether the header left it out (an optional column; its
    /// fields are empty then).
    pub absent: Vec<bool>,
}

/// Read `text` (from `source`) as a table with exactly the columns `columns`; every row's
/// fields come back reordered as `columns`.
pub(crate) fn read<'a>(
    text: &'a str,
    source: &str,
    columns: &[&str],
) -> Result<CsvTable<'a>, SimError> {
    read_optional(text, source, columns, &[])
}

/// [`read`], where the columns in `optional` may be left out of the header
/// ([`CsvTable::absent`]).
pub(crate) fn read_optional<'a>(
    text: &'a str,
    source: &str,
    columns: &[&str],
    optional: &[&str],
) -> Result<CsvTable<'a>, SimError> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let err = |line: usize, field: &str, value: &str, reason: String| {
        table_err(source, line, field, value, reason)
    };
    // A carriage return alone (classic Mac OS line ends) ends no line for `lines()`: the
    // whole file would be one header line. Named, with the line it ends.
    if let Some(line) = excite_grid::lone_cr_line(text) {
        return Err(err(
            line,
            "line end",
            "CR",
            "a carriage return (CR) alone ends this line (classic Mac line ends): the table's \
             lines must end with LF or CR LF — save the file with Unix or Windows line ends"
                .into(),
        ));
    }
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(k, l)| (k + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let (header_line, header) = lines.next().ok_or_else(|| {
        err(
            1,
            "header",
            "",
            "the table is empty (no header line)".into(),
        )
    })?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    if let Some(n) = names
        .iter()
        .find(|n| n.starts_with('"') || n.ends_with('"'))
    {
        return Err(err(
            header_line,
            n,
            n,
            "quoted column names are not read (the table has no quoting): write the name \
             without the quotes"
                .into(),
        ));
    }
    let mut col = vec![usize::MAX; columns.len()];
    for (k, name) in names.iter().enumerate() {
        match columns.iter().position(|c| c == name) {
            Some(c) if col[c] != usize::MAX => {
                return Err(err(header_line, name, name, "column appears twice".into()));
            }
            Some(c) => col[c] = k,
            None => {
                return Err(err(
                    header_line,
                    name,
                    name,
                    format!("unknown column (expected {})", columns.join(",")),
                ));
            }
        }
    }
    let absent: Vec<bool> = col.iter().map(|&c| c == usize::MAX).collect();
    if let Some(c) = col
        .iter()
        .zip(columns)
        .position(|(&c, name)| c == usize::MAX && !optional.contains(name))
    {
        return Err(err(
            header_line,
            columns[c],
            "",
            "missing column in the header".into(),
        ));
    }
    let mut rows = Vec::new();
    for (line, row) in lines {
        let cells: Vec<&str> = row.split(',').map(str::trim).collect();
        if cells.len() != names.len() {
            return Err(err(
                line,
                "row",
                row,
                format!(
                    "{} fields, the header has {}{}",
                    cells.len(),
                    names.len(),
                    if row.contains('"') {
                        " (quoted values are not read: a comma inside quotes splits the field)"
                    } else {
                        ""
                    }
                ),
            ));
        }
        if let Some(k) = cells
            .iter()
            .position(|c| c.starts_with('"') || c.ends_with('"'))
        {
            return Err(err(
                line,
                names[k],
                cells[k],
                "quoted values are not read (the table has no quoting): write the value \
                 without the quotes"
                    .into(),
            ));
        }
        rows.push((
            line,
            col.iter()
                .map(|&k| if k == usize::MAX { "" } else { cells[k] })
                .collect(),
        ));
    }
    Ok(CsvTable {
        header_line,
        rows,
        absent,
    })
}
