//! EDS (CiA 306) files: read a drive's electronic data sheet and check that the objects rtd maps and
//! writes exist, have the data type rtd uses, are PDO-mappable in the right direction and writable.
//! Startup code: it allocates, and its errors name the file's object, what it says and what rtd needs.
//!
//! What it does not do: DCF values, `$NODEID` arithmetic beyond reading it, compact PDO or compact
//! sub-object notation (`CompactSubObj`, each sub-index must have its section), or modules.

pub mod ini;

use crate::boot::BootConfig;
use crate::cia402::process;
use crate::od::{self, DataType, Described, Mapping};
use crate::sdo::Addr;
use core::fmt;
use std::collections::BTreeMap;

/// One object (or sub-object) of the file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EdsEntry {
    /// `ParameterName`.
    pub name: String,
    /// `DataType` (a CiA 301 type code).
    pub data_type: Option<u16>,
    /// `AccessType`, lower case (`ro`, `wo`, `rw`, `rwr`, `rww`, `const`).
    pub access: String,
    /// `PDOMapping` is 1.
    pub pdo_mapping: bool,
    /// `DefaultValue`, as written.
    pub default: Option<String>,
}

impl EdsEntry {
    /// Whether an SDO write is allowed.
    #[must_use]
    pub fn writable(&self) -> bool {
        matches!(self.access.as_str(), "rw" | "wo" | "rwr" | "rww")
    }
}

/// A parsed EDS: its entries by address.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct Eds {
    /// Every variable and sub-object (`[1018sub1]`), by index and sub-index; a plain `[6040]` is sub 0.
    pub entries: BTreeMap<Addr, EdsEntry>,
    /// `[DeviceInfo]` `ProductName`, if given.
    pub product: Option<String>,
}

/// Why a file is not an EDS rtd reads.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum EdsError {
    /// The INI syntax.
    #[error("{0}")]
    Ini(#[from] ini::IniError),
    /// A number (index, DataType) that does not parse.
    #[error("[{section}] {key} = {value:?} is not a number (decimal, or hex with 0x)")]
    Number {
        /// The section.
        section: String,
        /// The key.
        key: &'static str,
        /// The value.
        value: String,
    },
}

/// A number as EDS writes it: `0x` hex, a leading `0` octal is not used; `$NODEID+` parts are dropped.
#[must_use]
pub fn parse_number(text: &str) -> Option<u64> {
    let t = text.trim();
    let t = t.rsplit_once("$NODEID+").map_or(t, |(_, rest)| rest).trim();
    let t = t.strip_prefix("$NODEID").unwrap_or(t).trim();
    if let Some(hex) = t.strip_prefix("0x").or_else(|| t.strip_prefix("0X")) {
        u64::from_str_radix(hex, 16).ok()
    } else {
        t.parse().ok()
    }
}

/// The address of a section name: `6040` → 0x6040:00, `1A00sub2` → 0x1A00:02; `None` for the others.
fn section_addr(name: &str) -> Option<Addr> {
    let (index, sub) = match name.split_once("sub") {
        Some((i, s)) => (i, u8::from_str_radix(s, 16).ok()?),
        None => (name, 0),
    };
    if index.len() != 4 {
        return None;
    }
    Some(Addr::new(u16::from_str_radix(index, 16).ok()?, sub))
}

impl Eds {
    /// Parse an EDS file's text.
    ///
    /// # Errors
    /// [`EdsError`] for bad INI syntax or an unreadable `DataType`.
    pub fn parse(text: &str) -> Result<Eds, EdsError> {
        let sections = ini::parse(text)?;
        let mut eds = Eds {
            product: sections
                .get("deviceinfo")
                .and_then(|s| s.get("productname"))
                .cloned(),
            ..Eds::default()
        };
        for (name, keys) in &sections {
            let Some(addr) = section_addr(name) else { continue };
            let data_type =
                match keys.get("datatype") {
                    None => None,
                    Some(v) => Some(parse_number(v).and_then(|n| u16::try_from(n).ok()).ok_or_else(
                        || EdsError::Number {
                            section: name.clone(),
                            key: "DataType",
                            value: v.clone(),
                        },
                    )?),
                };
            let entry = EdsEntry {
                name: keys.get("parametername").cloned().unwrap_or_default(),
                data_type,
                access: keys
                    .get("accesstype")
                    .map(|a| a.to_ascii_lowercase())
                    .unwrap_or_default(),
                pdo_mapping: keys.get("pdomapping").and_then(|v| parse_number(v)) == Some(1),
                default: keys.get("defaultvalue").cloned(),
            };
            eds.entries.insert(addr, entry);
        }
        Ok(eds)
    }
}

/// One object of the file that does not fit what rtd does with it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct EdsProblem {
    /// The object.
    pub addr: Addr,
    /// What is wrong.
    pub kind: ProblemKind,
}

/// What is wrong with an object.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ProblemKind {
    /// The file does not have it.
    Missing,
    /// Its data type is not the one rtd uses.
    DataType {
        /// The file's code.
        file: Option<u16>,
        /// rtd's type.
        rtd: DataType,
    },
    /// rtd maps it into a PDO, the file says `PDOMapping=0`.
    NotMappable,
    /// rtd writes it at boot, the file says it is not writable.
    NotWritable {
        /// The file's `AccessType`.
        access: String,
    },
}

impl fmt::Display for EdsProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let object = Described(self.addr);
        match &self.kind {
            ProblemKind::Missing => write!(f, "{object}: not in the EDS, and rtd needs it"),
            ProblemKind::DataType { file, rtd } => {
                let file = file.map_or_else(|| "none".to_owned(), |c| format!("{c:#06x}"));
                write!(
                    f,
                    "{object}: DataType {file} in the EDS, rtd uses {} ({:#06x})",
                    rtd.name(),
                    *rtd as u16
                )
            }
            ProblemKind::NotMappable => {
                write!(f, "{object}: PDOMapping=0 in the EDS, and rtd maps it into a PDO")
            }
            ProblemKind::NotWritable { access } => {
                write!(
                    f,
                    "{object}: AccessType={access} in the EDS, and rtd writes it at boot"
                )
            }
        }
    }
}

impl Eds {
    fn check_type(&self, addr: Addr, rtd: DataType, out: &mut Vec<EdsProblem>) -> Option<&EdsEntry> {
        let Some(e) = self.entries.get(&addr) else {
            out.push(EdsProblem {
                addr,
                kind: ProblemKind::Missing,
            });
            return None;
        };
        if e.data_type != Some(rtd as u16) {
            out.push(EdsProblem {
                addr,
                kind: ProblemKind::DataType {
                    file: e.data_type,
                    rtd,
                },
            });
        }
        Some(e)
    }

    /// Every problem the drive's file has with what `config`'s boot writes and maps: the PDO objects
    /// (existing, typed, mappable) and every object of the boot's SDO writes (existing, typed, writable).
    #[must_use]
    pub fn check(&self, config: &BootConfig) -> Vec<EdsProblem> {
        let mut out = Vec::new();
        let rpdo = process::rpdo1(config.mode);
        for v in process::TPDO1.iter().chain(&process::TPDO2).chain(&rpdo) {
            if let Some(e) = self.check_type(v.addr, v.data_type, &mut out)
                && v.mapping != Mapping::None
                && !e.pdo_mapping
            {
                out.push(EdsProblem {
                    addr: v.addr,
                    kind: ProblemKind::NotMappable,
                });
            }
        }
        let mut seen = Vec::new();
        for w in config.writes() {
            if seen.contains(&w.addr) {
                continue;
            }
            seen.push(w.addr);
            let rtd = od::variable(w.addr).map_or(
                match w.len {
                    1 => DataType::Unsigned8,
                    2 => DataType::Unsigned16,
                    _ => DataType::Unsigned32,
                },
                |v| v.data_type,
            );
            if let Some(e) = self.check_type(w.addr, rtd, &mut out)
                && !e.writable()
            {
                out.push(EdsProblem {
                    addr: w.addr,
                    kind: ProblemKind::NotWritable {
                        access: e.access.clone(),
                    },
                });
            }
        }
        out
    }
}

#[cfg(test)]
mod tests;
