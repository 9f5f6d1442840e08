//! DYR records → device data: a record of a registered device model
//! ([`DeviceData::MODELS`]) becomes that device's parameters through the names it
//! declares ([`super::Device::TABLE`]), which are the PSS/E names of the DYR schemas
//! (`excite_grid::psse::SCHEMAS`). Not wired into studies yet.
//!
//! Bases: PSS/E gives governor and stabilizer data on the machine's MVA base (MBASE). A
//! model that declares `MBASE/SBASE` takes the ratio and converts itself; TGOV1, whose
//! table is on the system base, is converted here: R/(MBASE/SBASE), VMAX, VMIN and Dt
//! times MBASE/SBASE. Exciter data are in pu of the machine's field base, independent of
//! the MVA base.

use excite_grid::psse::DyrRecord;

use super::DeviceData;
use super::ieeeg1::BASE_RATIO;
use crate::SimError;

/// The device data of `record`, whose machine has MVA base `mbase` on a system of base
/// `sbase` [MVA]; `None` when the record's model is not a registered device (a machine
/// model, or an unsupported one: `excite_grid::psse::check_models` reports those).
/// `Err`: a parameter the schema lacks, or a value the device refuses (named).
pub fn device_from_dyr(
    record: &DyrRecord,
    mbase: f64,
    sbase: f64,
) -> Option<Result<DeviceData, SimError>> {
    let model = record.model.as_str();
    let table = DeviceData::table_params(model)?;
    let machine = record.machine();
    let ratio = mbase / sbase;
    let mut values = Vec::with_capacity(table.len());
    for p in table {
        let v = if p.name == BASE_RATIO.name {
            Some(ratio)
        } else {
            record.param(p.name)
        };
        let Some(v) = v else {
            return Some(Err(SimError::DeviceInit {
                machine,
                device: model.into(),
                reason: format!(
                    "the DYR record (line {}) has no parameter `{}`, which the device declares",
                    record.line, p.name
                ),
            }));
        };
        values.push(v);
    }
    if model == "TGOV1" {
        for (p, v) in table.iter().zip(values.iter_mut()) {
            match p.name {
                "R" => *v /= ratio,
                "VMAX" | "VMIN" | "Dt" => *v *= ratio,
                _ => {}
            }
        }
    }
    DeviceData::from_table(model, &machine, &values)
}
