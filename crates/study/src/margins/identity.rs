//! What a stored result was computed from, by content: the identity of a sweep folder
//! (`spec.json`) and of a design grid (`design_spec.json`), and the bounded reading of
//! the files such a folder holds.
//!
//! An [`Identity`] is the SHA-256 of each input that determines the numbers: the design
//! as merged after `extends` (every section — `[simulation]`, `[control]`, `[cmpc]`, and
//! any section added later, such as stability criteria — so no setting of the file can
//! change the cells unnoticed), the bytes of its data files (network, machine table,
//! controls table) and the controller variants as built (the command-line overrides
//! included). SHA-256 (crate `sha2`) is stable across runs, platforms and Rust versions,
//! unlike std's `DefaultHasher`.

use std::io::Read;
use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::design_file::DesignFile;
use crate::{Error, Study, Variant};

/// Content hashes (SHA-256, hex) of what determines a stored result.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Identity {
    /// The design after `extends` (its merged TOML document, as canonical JSON).
    pub design: String,
    /// The network file (`[system] network`).
    pub network: String,
    /// The machine table (`[system] machines`).
    pub machines: String,
    /// The controls table (`[system] controls`), if the design has one.
    pub controls: Option<String>,
    /// The device table (`[system] devices`), if the design has one.
    #[serde(default)]
    pub devices: Option<String>,
    /// The controller variants as built (kind, Lie source, sampling, constraint sets,
    /// speed reference), in order.
    pub controllers: String,
}

fn hex(bytes: &[u8]) -> String {
    let digest = Sha256::digest(bytes);
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

fn file_hash(file: &DesignFile, key: &str, path: &str) -> Result<String, Error> {
    if key == "machines" && path == crate::design_file::CLASSICAL_DEFAULT {
        // No file: the rule and its parameters are part of the design's own hash.
        return Ok(hex(path.as_bytes()));
    }
    let p = file.resolve(path);
    std::fs::read(&p)
        .map(|b| hex(&b))
        .map_err(|e| Error::Input(format!("{}: [system] {key}: {e}", p.display())))
}

impl Identity {
    /// The identity of `study` (as loaded from its design file) with `variants`.
    pub fn of(study: &Study, variants: &[Variant]) -> Result<Self, Error> {
        let file = &study.file;
        // The effective document: after `extends` and the `--set` overrides.
        let merged = file.effective_table()?;
        let design = serde_json::to_string(&merged)
            .map_err(|e| Error::Runtime(format!("{}: {e}", file.path.display())))?;
        let s = &file.spec.system;
        Ok(Identity {
            design: hex(design.as_bytes()),
            network: file_hash(file, "network", &s.network)?,
            machines: file_hash(file, "machines", &s.machines)?,
            controls: match &s.controls {
                Some(c) => Some(file_hash(file, "controls", c)?),
                None => None,
            },
            devices: match &s.devices {
                Some(d) => Some(file_hash(file, "devices", d)?),
                None => None,
            },
            // Debug of the variants: every field, f64 in shortest round-trip form.
            controllers: hex(format!("{variants:?}").as_bytes()),
        })
    }

    /// The components that differ between `self` (stored) and `now`, each named with
    /// the file it stands for in `study` (when known).
    pub fn differences(&self, now: &Identity, study: Option<&Study>) -> Vec<String> {
        let path = |key: &str| -> String {
            let Some(st) = study else {
                return String::new();
            };
            let s = &st.file.spec.system;
            let p = match key {
                "design" => Some(st.file.path.clone()),
                "network" => Some(st.file.resolve(&s.network)),
                "machines" => Some(st.file.resolve(&s.machines)),
                "controls" => s.controls.as_deref().map(|c| st.file.resolve(c)),
                "devices" => s.devices.as_deref().map(|d| st.file.resolve(d)),
                _ => None,
            };
            p.map_or(String::new(), |p| format!(", {}", p.display()))
        };
        let short = |h: Option<&String>| h.map_or("none".to_string(), |h| format!("{:.12}…", h));
        let mut out = Vec::new();
        let pairs = [
            (
                "design",
                "the design (after `extends`)",
                Some(&self.design),
                Some(&now.design),
            ),
            (
                "network",
                "the network",
                Some(&self.network),
                Some(&now.network),
            ),
            (
                "machines",
                "the machine table",
                Some(&self.machines),
                Some(&now.machines),
            ),
            (
                "controls",
                "the controls table",
                self.controls.as_ref(),
                now.controls.as_ref(),
            ),
            (
                "devices",
                "the device table",
                self.devices.as_ref(),
                now.devices.as_ref(),
            ),
            (
                "controllers",
                "the controller settings",
                Some(&self.controllers),
                Some(&now.controllers),
            ),
        ];
        for (key, what, old, new) in pairs {
            if old != new {
                out.push(format!(
                    "{what} differs (identity.{key}{}: sha256 {} in the folder, {} now)",
                    path(key),
                    short(old),
                    short(new)
                ));
            }
        }
        out
    }
}

/// The keys whose values differ between two JSON objects (stored, now), as
/// `key: old in the folder, new now`; `identity` is compared by [`Identity::differences`].
pub fn json_differences(
    old: &serde_json::Value,
    new: &serde_json::Value,
    study: Option<&Study>,
) -> Vec<String> {
    let empty = serde_json::Map::new();
    let (a, b) = (
        old.as_object().unwrap_or(&empty),
        new.as_object().unwrap_or(&empty),
    );
    let show = |v: Option<&serde_json::Value>| -> String {
        let s = v.map_or("(absent)".to_string(), |v| v.to_string());
        if s.chars().count() > 80 {
            format!("{}…", s.chars().take(80).collect::<String>())
        } else {
            s
        }
    };
    let mut keys: Vec<&String> = a.keys().chain(b.keys()).collect();
    keys.sort();
    keys.dedup();
    let mut out = Vec::new();
    for k in keys {
        let (x, y) = (a.get(k), b.get(k));
        if x == y {
            continue;
        }
        if k == "identity" {
            let parse = |v: Option<&serde_json::Value>| {
                v.and_then(|v| serde_json::from_value::<Identity>(v.clone()).ok())
            };
            match (parse(x), parse(y)) {
                (Some(i), Some(j)) => out.extend(i.differences(&j, study)),
                (None, _) => out.push(
                    "the folder records no content identity of its inputs (written by an \
                     older excite, or edited)"
                        .into(),
                ),
                (_, None) => out.push("identity: not recorded now".into()),
            }
            continue;
        }
        out.push(format!("{k}: {} in the folder, {} now", show(x), show(y)));
    }
    out
}

/// The numbered records `0.json … (n−1).json` of `folder` (none when it does not exist),
/// each read within `limit` bytes ([`read_bounded`]), parsed and checked by
/// `check(path, index, &record)`, in index order. Files that are not `*.json` (temporary
/// files of an interrupted write) are passed over; any other `*.json` is an error. `item`
/// and `whole` name a record and what it belongs to in messages (`cell`, `the sweep`),
/// `what` a record's kind (`a sweep cell`).
pub fn read_numbered<T: serde::de::DeserializeOwned>(
    folder: &Path,
    n: usize,
    (item, whole, what): (&str, &str, &str),
    limit: u64,
    check: impl Fn(&Path, usize, &T) -> Result<(), Error>,
) -> Result<Vec<(usize, T)>, Error> {
    let io = |e: std::io::Error| Error::Runtime(format!("{}: {e}", folder.display()));
    let entries = match std::fs::read_dir(folder) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io(e)),
    };
    let mut out = Vec::new();
    for entry in entries {
        let p = entry.map_err(io)?.path();
        if p.extension().and_then(|e| e.to_str()) != Some("json") {
            continue;
        }
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or_default();
        let k = match name
            .strip_suffix(".json")
            .and_then(|s| s.parse::<usize>().ok())
        {
            Some(k) if format!("{k}.json") == name => k,
            _ => {
                return Err(Error::Input(format!(
                    "{}: not a {item} of {whole} (its {n} {item}s are 0.json … {}.json)",
                    p.display(),
                    n.saturating_sub(1)
                )));
            }
        };
        let text = read_bounded(&p, limit, what)?;
        let record: T = serde_json::from_str(&text)
            .map_err(|e| Error::Input(format!("{}: not {what}: {e}", p.display())))?;
        check(&p, k, &record)?;
        out.push((k, record));
    }
    out.sort_by_key(|(k, _)| *k);
    Ok(out)
}

/// Read `path` as UTF-8 text of at most `limit` bytes: a regular file (a symlink is
/// followed, but to a regular file only: `/dev/zero` is refused, not read), refused
/// whole when larger. `what` names the file's role in messages.
pub fn read_bounded(path: &Path, limit: u64, what: &str) -> Result<String, Error> {
    let bad = |m: String| Error::Input(format!("{}: {m}", path.display()));
    let meta = std::fs::metadata(path).map_err(|e| bad(format!("cannot read {what}: {e}")))?;
    if !meta.is_file() {
        let kind = if meta.is_dir() {
            "a folder"
        } else {
            "a device, socket or pipe"
        };
        return Err(bad(format!(
            "not a regular file ({kind}); {what} is a plain file"
        )));
    }
    let too_big = |n: u64| {
        bad(format!(
            "{n} bytes: larger than {what} can be ({limit} bytes at most)"
        ))
    };
    if meta.len() > limit {
        return Err(too_big(meta.len()));
    }
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(limit + 1).read_to_end(&mut bytes))
        .map_err(|e| bad(format!("cannot read {what}: {e}")))?;
    if bytes.len() as u64 > limit {
        return Err(too_big(bytes.len() as u64));
    }
    String::from_utf8(bytes).map_err(|e| bad(format!("{what} is not UTF-8 text: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hashes_are_sha256() {
        // FIPS 180-2 test vector.
        assert_eq!(
            hex(b"abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }

    #[test]
    fn differences_name_the_keys() {
        let a = serde_json::json!({"tol_s": 0.002, "faults": ["bus:16"]});
        let b = serde_json::json!({"tol_s": 0.001, "faults": ["bus:16"]});
        let d = json_differences(&a, &b, None);
        assert_eq!(d, vec!["tol_s: 0.002 in the folder, 0.001 now".to_string()]);
    }
}
