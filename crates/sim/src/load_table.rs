//! The per-bus load table (`[loads] table` of a design): a load model per bus, which
//! replaces the uniform `[loads]` model at that bus ([`crate::loads`]).
//!
//! Format (the project's CSV rules, [`crate::csv_table`]): the columns
//! `bus,kp,kq,p_z,p_i,p_p,q_z,q_i,q_p`, one row per bus. For each power give either the
//! exponent (`kp` / `kq`: P = P0·(V/V0)^kp) and leave its three ZIP shares empty, or the
//! ZIP shares (`p_z,p_i,p_p` / `q_z,q_i,q_p`, summing to 1) and leave the exponent empty.
//! The low-voltage conversion thresholds are the uniform model's. A bus listed twice, a
//! bus the network does not have or that carries no load, both or neither form for a
//! power, and a value out of range are errors naming the file, the line, the column and
//! the value.
//!
//! ```text
//! bus,kp,kq,p_z,p_i,p_p,q_z,q_i,q_p
//! 3,0,2,,,,,,
//! 4,,,0.3,0.3,0.4,1,0,0
//! ```

use crate::SimError;
use crate::csv_table::{read, read_file, table_err};
use crate::loads::{LoadCharacteristic, LoadModel};

const COLUMNS: [&str; 9] = ["bus", "kp", "kq", "p_z", "p_i", "p_p", "q_z", "q_i", "q_p"];

/// One bus's load model and the line that gave it.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadRow {
    /// Bus id (as in the network data).
    pub bus: u32,
    /// 1-based line of the table.
    pub line: usize,
    pub model: LoadModel,
}

/// The per-bus load models of a table (empty: every load has the uniform model).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LoadTable {
    /// Where the table was read (for messages).
    pub source: String,
    /// Rows in table order, one per bus.
    pub rows: Vec<LoadRow>,
}

impl LoadTable {
    /// Read the table file `path`; the rows take the conversion thresholds of `uniform`.
    pub fn from_csv_file(path: &std::path::Path, uniform: &LoadModel) -> Result<Self, SimError> {
        let text = read_file(path, "the load table")?;
        Self::from_csv_str(&text, &path.display().to_string(), uniform)
    }

    /// Read a table from its text (`source` names it in messages).
    pub fn from_csv_str(text: &str, source: &str, uniform: &LoadModel) -> Result<Self, SimError> {
        let table = read(text, source, &COLUMNS)?;
        let mut rows: Vec<LoadRow> = Vec::with_capacity(table.rows.len());
        for (line, f) in &table.rows {
            let err =
                |col: usize, reason: String| table_err(source, *line, COLUMNS[col], f[col], reason);
            let bus: u32 = f[0]
                .parse()
                .map_err(|_| err(0, "a bus id is a non-negative integer".into()))?;
            if let Some(first) = rows.iter().find(|r| r.bus == bus) {
                return Err(err(
                    0,
                    format!("bus {bus} is listed twice (first at line {})", first.line),
                ));
            }
            let number = |col: usize| -> Result<Option<f64>, SimError> {
                if f[col].is_empty() {
                    return Ok(None);
                }
                match f[col].parse::<f64>() {
                    Ok(v) if v.is_finite() => Ok(Some(v)),
                    _ => Err(err(col, "not a finite number".into())),
                }
            };
            // One power: its exponent column and its three share columns.
            let power =
                |k_col: usize, shares: [usize; 3]| -> Result<LoadCharacteristic, SimError> {
                    let k = number(k_col)?;
                    let zip = [number(shares[0])?, number(shares[1])?, number(shares[2])?];
                    let given = zip.iter().filter(|s| s.is_some()).count();
                    let c = match (k, given) {
                        (Some(k), 0) => LoadCharacteristic::Exponential(k),
                        (None, 3) => LoadCharacteristic::Zip {
                            z: zip[0].unwrap_or(0.0),
                            i: zip[1].unwrap_or(0.0),
                            p: zip[2].unwrap_or(0.0),
                        },
                        (Some(_), _) => {
                            return Err(err(
                                k_col,
                                format!(
                                    "give either the exponent or the ZIP shares `{}`, not both",
                                    shares.map(|c| COLUMNS[c]).join(",")
                                ),
                            ));
                        }
                        (None, _) => {
                            return Err(err(
                                k_col,
                                format!(
                                    "give the exponent, or all three ZIP shares `{}`",
                                    shares.map(|c| COLUMNS[c]).join(",")
                                ),
                            ));
                        }
                    };
                    let key = match c {
                        LoadCharacteristic::Exponential(_) => COLUMNS[k_col].to_string(),
                        LoadCharacteristic::Zip { .. } => shares.map(|c| COLUMNS[c]).join(","),
                    };
                    c.check(&key).map_err(|e| match e {
                        SimError::InvalidSetting { value, reason, .. } => {
                            table_err(source, *line, &key, &value, reason)
                        }
                        other => other,
                    })?;
                    Ok(c)
                };
            let model = LoadModel {
                p: power(1, [3, 4, 5])?,
                q: power(2, [6, 7, 8])?,
                ..*uniform
            };
            rows.push(LoadRow {
                bus,
                line: *line,
                model,
            });
        }
        Ok(LoadTable {
            source: source.to_string(),
            rows,
        })
    }

    /// The model of bus `bus`, if the table lists it.
    pub fn get(&self, bus: u32) -> Option<&LoadModel> {
        self.rows.iter().find(|r| r.bus == bus).map(|r| &r.model)
    }

    /// Whether every listed bus has a constant-impedance load (true when empty).
    pub fn is_impedance(&self) -> bool {
        self.rows.iter().all(|r| r.model.is_impedance())
    }

    /// Check every row's model (as the uniform one is checked).
    pub fn validate(&self) -> Result<(), SimError> {
        for r in &self.rows {
            r.model.validate().map_err(|e| SimError::MachineMatch {
                file: self.source.clone(),
                reason: format!("line {} (bus {}): {e}", r.line, r.bus),
            })?;
        }
        Ok(())
    }

    /// Every listed bus is a bus of `network` with a load.
    pub fn check_buses(&self, network: &excite_grid::Network) -> Result<(), SimError> {
        for r in &self.rows {
            let reason = match network.bus_index(r.bus) {
                None => format!("no bus {} in network `{}`", r.bus, network.name),
                Some(i) => {
                    let b = &network.buses[i];
                    if b.pd != 0.0 || b.qd != 0.0 || b.pi != 0.0 || b.qi != 0.0 {
                        continue;
                    }
                    format!(
                        "bus {} carries no load in network `{}` (nothing for a load model to act on)",
                        r.bus, network.name
                    )
                }
            };
            return Err(table_err(
                &self.source,
                r.line,
                "bus",
                &r.bus.to_string(),
                reason,
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const HEAD: &str = "bus,kp,kq,p_z,p_i,p_p,q_z,q_i,q_p\n";

    fn parse(rows: &str) -> Result<LoadTable, SimError> {
        LoadTable::from_csv_str(&format!("{HEAD}{rows}"), "loads.csv", &LoadModel::default())
    }

    #[test]
    fn rows_give_exponential_or_zip_models_per_power() {
        let t = parse("3,0,2,,,,,,\n4,,,0.3,0.3,0.4,1,0,0\n").unwrap();
        assert_eq!(t.get(3).unwrap().p, LoadCharacteristic::Exponential(0.0));
        assert_eq!(t.get(3).unwrap().q, LoadCharacteristic::Exponential(2.0));
        assert_eq!(
            t.get(4).unwrap().p,
            LoadCharacteristic::Zip {
                z: 0.3,
                i: 0.3,
                p: 0.4
            }
        );
        assert!(t.get(4).unwrap().q.is_impedance());
        assert!(t.get(5).is_none());
        assert!(!t.is_impedance());
        assert_eq!(t.get(3).unwrap().power_to_impedance_below, 0.7);
    }

    #[test]
    fn bad_rows_are_named_with_line_column_and_value() {
        for (rows, needle) in [
            (
                "3,0,2,,,,,,\n3,1,1,,,,,,\n",
                "listed twice (first at line 2)",
            ),
            (
                "3,0,,,,,,,\n",
                "give the exponent, or all three ZIP shares `q_z,q_i,q_p`",
            ),
            ("3,0,2,1,0,0,,,\n", "not both"),
            ("3,,2,0.5,0.5,,,,\n", "all three ZIP shares"),
            ("3,,2,0.5,0.6,0,,,\n", "sum to 1"),
            ("3,-1,2,,,,,,\n", "[0, 10]"),
            ("x,0,2,,,,,,\n", "column `bus` = \"x\""),
            (
                "3,nan,2,,,,,,\n",
                "column `kp` = \"nan\": not a finite number",
            ),
        ] {
            let e = parse(rows).unwrap_err().to_string();
            assert!(e.contains("loads.csv:"), "{e}");
            assert!(e.contains(needle), "{rows:?}: {e}");
        }
    }
}
