//! The device table (CSV, long format): any registered device model on any machine, its
//! parameters by the names the model declares ([`crate::device::Device::TABLE`]), so a
//! new device needs no new column anywhere.
//!
//! Format, as the other tables (`#` comments, a byte-order mark skipped, no quoting):
//! the header `machine,device,parameter,value` (any order), then one parameter per row:
//!
//! ```text
//! machine,device,parameter,value
//! G5,SEXS,TA/TB,0.1
//! G5,SEXS,TB,10
//! …
//! ```
//!
//! - `machine`: a machine of the machine table (`G5`); `device`: a registered model
//!   (`DC1A`, `TGOV1`, `PSS1A`, `SEXS`); `parameter`: one of the model's declared names,
//!   each exactly once per machine and model; `value`: a finite number, in the unit the
//!   model declares (pu on the machine's field base for exciters as tabulated, the
//!   100 MVA system base for governors, s for time constants).
//! - Applied after the machine table and the controls table, a machine's device from this
//!   table **replaces** its device of the same role (an exciter also the machine table's
//!   first-order `TYPE2`): the table says what the machine has. Two devices of one role on a
//!   machine in this table are refused.
//!
//! Errors are [`SimError::MachineTable`] naming the file, line, column and value; a
//! device parameter outside its declared range is the model's own error
//! ([`SimError::DeviceParameter`]) prefixed with the line.

use std::collections::BTreeMap;
use std::path::Path;

use crate::SimError;
use crate::csv_table::table_err;
use crate::device::DeviceData;
use crate::machine_table::MachineTable;

/// The columns of a device table.
pub const COLUMNS: [&str; 4] = ["machine", "device", "parameter", "value"];

/// One machine's device from the table.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceRow {
    /// Machine name, e.g. `G5`.
    pub machine: String,
    /// The device with its parameters.
    pub device: DeviceData,
    /// Line of its first parameter (1-based, for messages).
    pub line: usize,
}

/// A device table: its devices in the order of their first line.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceTable {
    /// Where the table came from (for messages).
    pub source: String,
    pub devices: Vec<DeviceRow>,
}

impl DeviceTable {
    /// Read and parse a device table.
    pub fn read(path: &Path) -> Result<Self, SimError> {
        let text = crate::csv_table::read_file(path, "the device table")?;
        Self::parse(&text, &path.display().to_string())
    }

    /// Parse a device table; `source` names it in messages.
    pub fn parse(text: &str, source: &str) -> Result<Self, SimError> {
        let err = |line: usize, field: &str, value: &str, reason: String| {
            table_err(source, line, field, value, reason)
        };
        let table = crate::csv_table::read(text, source, &COLUMNS)?;
        // (machine, model) → first line, values by parameter name with their lines.
        type Group<'a> = (usize, BTreeMap<&'a str, (f64, usize)>);
        let mut groups: Vec<((String, String), Group)> = Vec::new();
        for (line, f) in &table.rows {
            let (machine, model, name, value) = (f[0], f[1], f[2], f[3]);
            if machine.is_empty() {
                return Err(err(*line, "machine", machine, "empty machine name".into()));
            }
            let Some(params) = DeviceData::table_params(model) else {
                return Err(err(
                    *line,
                    "device",
                    model,
                    format!(
                        "unknown device model (registered: {})",
                        DeviceData::MODELS.join(", ")
                    ),
                ));
            };
            let Some(param) = params.iter().find(|p| p.name == name) else {
                let names: Vec<&str> = params.iter().map(|p| p.name).collect();
                return Err(err(
                    *line,
                    "parameter",
                    name,
                    format!(
                        "{model} has no such parameter (it has {})",
                        names.join(", ")
                    ),
                ));
            };
            let v: f64 = value
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| {
                    err(
                        *line,
                        "value",
                        value,
                        format!(
                            "{model} {}: expected a finite number [{}]",
                            param.name, param.unit
                        ),
                    )
                })?;
            let key = (machine.to_string(), model.to_string());
            let group = match groups.iter_mut().find(|(k, _)| *k == key) {
                Some((_, g)) => g,
                None => {
                    groups.push((key, (*line, BTreeMap::new())));
                    &mut groups.last_mut().expect("pushed").1
                }
            };
            if let Some((_, first)) = group.1.insert(param.name, (v, *line)) {
                return Err(err(
                    *line,
                    "parameter",
                    name,
                    format!("{machine} {model} {name} is given twice (first at line {first})"),
                ));
            }
        }
        let mut devices: Vec<DeviceRow> = Vec::new();
        for ((machine, model), (line, values)) in groups {
            let params = DeviceData::table_params(&model).expect("checked above");
            let mut ordered = Vec::with_capacity(params.len());
            for p in params {
                match values.get(p.name) {
                    Some((v, _)) => ordered.push(*v),
                    None => {
                        return Err(err(
                            line,
                            "parameter",
                            p.name,
                            format!("{machine} {model}: parameter {} is missing", p.name),
                        ));
                    }
                }
            }
            let device = DeviceData::from_table(&model, &machine, &ordered)
                .expect("a registered model")
                .map_err(|e| err(line, "value", &model, e.to_string()))?;
            if let Some(other) = devices
                .iter()
                .find(|d| d.machine == machine && d.device.role() == device.role())
            {
                return Err(err(
                    line,
                    "device",
                    &model,
                    format!(
                        "{machine}'s {} is given already in this table ({}, line {})",
                        device.role().as_str(),
                        other.device.name(),
                        other.line
                    ),
                ));
            }
            devices.push(DeviceRow {
                machine,
                device,
                line,
            });
        }
        Ok(DeviceTable {
            source: source.to_string(),
            devices,
        })
    }

    /// Give each machine its devices from the table, replacing a device of the same role
    /// (for an exciter, also the machine table's TYPE2). A machine the table names that the
    /// machine table does not have is an error.
    pub fn apply(&self, table: &mut MachineTable) -> Result<(), SimError> {
        for row in &self.devices {
            let Some(m) = table.machines.iter_mut().find(|m| m.name == row.machine) else {
                return Err(table_err(
                    &self.source,
                    row.line,
                    "machine",
                    &row.machine,
                    format!("no such machine in {}", table.source),
                ));
            };
            let role = row.device.role();
            m.devices.retain(|d| d.role() != role);
            m.devices.push(row.device.clone());
        }
        Ok(())
    }
}
