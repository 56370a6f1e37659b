//! A small DBC reader for the agreement tests: messages (`BO_`), signals (`SG_`) and value tables
//! (`VAL_`). It understands exactly the subset `rtd_joint.dbc` uses (no multiplexing, no extended
//! ids) and fails loudly on anything it does not understand inside a message, so a DBC edit that the
//! tests cannot check does not pass silently.

use std::collections::BTreeMap;

#[derive(Clone, Debug, PartialEq)]
pub struct DbcSignal {
    pub name: String,
    /// DBC start bit (for little-endian signals: the LSB's bit position, bit 0 = byte 0 LSB).
    pub start_bit: u32,
    pub length: u32,
    pub little_endian: bool,
    pub signed: bool,
    pub factor: f64,
    pub offset: f64,
    pub min: f64,
    pub max: f64,
    pub unit: String,
    pub receivers: Vec<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct DbcMessage {
    pub id: u32,
    pub name: String,
    pub dlc: usize,
    pub sender: String,
    pub signals: Vec<DbcSignal>,
    /// Value tables by signal name: raw value -> label.
    pub values: BTreeMap<String, BTreeMap<i64, String>>,
}

#[derive(Clone, Debug, Default)]
pub struct Dbc {
    pub nodes: Vec<String>,
    pub messages: Vec<DbcMessage>,
}

impl DbcSignal {
    /// Raw integer range representable by the signal's bits.
    pub fn raw_range(&self) -> (i64, i64) {
        if self.signed {
            (-(1i64 << (self.length - 1)), (1i64 << (self.length - 1)) - 1)
        } else {
            (0, (1i64 << self.length) - 1)
        }
    }

    /// The raw value in `data` (little-endian only, which is all this DBC uses).
    pub fn extract_raw(&self, data: &[u8; 8]) -> i64 {
        assert!(
            self.little_endian,
            "{}: Motorola signals are not supported",
            self.name
        );
        let word = u64::from_le_bytes(*data);
        let mask = if self.length == 64 {
            u64::MAX
        } else {
            (1u64 << self.length) - 1
        };
        let raw = (word >> self.start_bit) & mask;
        if self.signed && raw & (1 << (self.length - 1)) != 0 {
            (raw | !mask) as i64
        } else {
            raw as i64
        }
    }

    /// Write `raw` into `data` (little-endian only).
    pub fn insert_raw(&self, data: &mut [u8; 8], raw: i64) {
        assert!(self.little_endian);
        let mask = (1u64 << self.length) - 1;
        let mut word = u64::from_le_bytes(*data);
        word &= !(mask << self.start_bit);
        word |= ((raw as u64) & mask) << self.start_bit;
        *data = word.to_le_bytes();
    }

    pub fn decode(&self, data: &[u8; 8]) -> f64 {
        self.extract_raw(data) as f64 * self.factor + self.offset
    }

    /// Physical -> raw as a DBC tool does it: round((phys - offset) / factor).
    pub fn to_raw(&self, phys: f64) -> i64 {
        ((phys - self.offset) / self.factor).round() as i64
    }

    /// Bit mask (over the 64-bit little-endian payload word) of the signal's bits.
    pub fn bit_mask(&self) -> u64 {
        ((1u64 << self.length) - 1) << self.start_bit
    }
}

impl DbcMessage {
    pub fn signal(&self, name: &str) -> &DbcSignal {
        self.signals
            .iter()
            .find(|s| s.name == name)
            .unwrap_or_else(|| panic!("{}: no signal {name}", self.name))
    }

    /// Bits of the payload word covered by some signal.
    pub fn covered_bits(&self) -> u64 {
        self.signals.iter().fold(0, |m, s| m | s.bit_mask())
    }

    /// Every signal's physical value in `data`.
    pub fn decode(&self, data: &[u8; 8]) -> BTreeMap<String, f64> {
        self.signals
            .iter()
            .map(|s| (s.name.clone(), s.decode(data)))
            .collect()
    }
}

impl Dbc {
    pub fn message(&self, id: u32) -> &DbcMessage {
        self.messages
            .iter()
            .find(|m| m.id == id)
            .unwrap_or_else(|| panic!("no DBC message {id:#x}"))
    }

    pub fn parse(text: &str) -> Result<Dbc, String> {
        let mut dbc = Dbc::default();
        let mut in_message = false;
        for (lineno, raw_line) in text.lines().enumerate() {
            let line = raw_line.trim();
            let err = |what: &str| format!("line {}: {what}: {raw_line}", lineno + 1);
            if line.is_empty() {
                in_message = false;
                continue;
            }
            if let Some(rest) = line.strip_prefix("BU_:") {
                dbc.nodes = rest.split_whitespace().map(str::to_owned).collect();
            } else if let Some(rest) = line.strip_prefix("BO_ ") {
                let (head, sender) = rest.split_once(':').ok_or_else(|| err("BO_ without ':'"))?;
                let mut head = head.split_whitespace();
                let id = head
                    .next()
                    .ok_or_else(|| err("BO_ id"))?
                    .parse()
                    .map_err(|_| err("BO_ id"))?;
                let name = head.next().ok_or_else(|| err("BO_ name"))?.to_owned();
                let mut tail = sender.split_whitespace();
                let dlc = tail
                    .next()
                    .ok_or_else(|| err("BO_ dlc"))?
                    .parse()
                    .map_err(|_| err("BO_ dlc"))?;
                let sender = tail.next().ok_or_else(|| err("BO_ sender"))?.to_owned();
                dbc.messages.push(DbcMessage {
                    id,
                    name,
                    dlc,
                    sender,
                    signals: vec![],
                    values: BTreeMap::new(),
                });
                in_message = true;
            } else if let Some(rest) = line.strip_prefix("SG_ ") {
                if !in_message {
                    return Err(err("SG_ outside a message"));
                }
                let sig = parse_signal(rest).map_err(|e| err(&e))?;
                dbc.messages
                    .last_mut()
                    .ok_or_else(|| err("no message"))?
                    .signals
                    .push(sig);
            } else if let Some(rest) = line.strip_prefix("VAL_ ") {
                let rest = rest.trim_end_matches(';').trim();
                let (id, rest) = rest.split_once(' ').ok_or_else(|| err("VAL_ id"))?;
                let (sig, rest) = rest.trim().split_once(' ').ok_or_else(|| err("VAL_ signal"))?;
                let id: u32 = id.parse().map_err(|_| err("VAL_ id"))?;
                let mut table = BTreeMap::new();
                let mut parts = rest.split('"');
                while let Some(num) = parts.next() {
                    let num = num.trim();
                    if num.is_empty() {
                        break;
                    }
                    let label = parts.next().ok_or_else(|| err("VAL_ label"))?;
                    table.insert(num.parse().map_err(|_| err("VAL_ value"))?, label.to_owned());
                }
                let msg = dbc
                    .messages
                    .iter_mut()
                    .find(|m| m.id == id)
                    .ok_or_else(|| err("VAL_ for unknown id"))?;
                msg.values.insert(sig.to_owned(), table);
            } else if in_message {
                return Err(err("unexpected line inside a message"));
            }
        }
        Ok(dbc)
    }
}

/// `Name : start|len@order sign (factor,offset) [min|max] "unit" receivers`
fn parse_signal(s: &str) -> Result<DbcSignal, String> {
    let (name, rest) = s.split_once(':').ok_or("SG_ without ':'")?;
    let name = name.trim();
    if name.contains(' ') {
        return Err(format!("multiplexed signal {name} not supported"));
    }
    let rest = rest.trim();
    let (layout, rest) = rest.split_once(' ').ok_or("SG_ layout")?;
    let (start, rest_l) = layout.split_once('|').ok_or("SG_ start|len")?;
    let (len, order_sign) = rest_l.split_once('@').ok_or("SG_ @")?;
    let mut os = order_sign.chars();
    let little_endian = match os.next() {
        Some('1') => true,
        Some('0') => false,
        _ => return Err("byte order".into()),
    };
    let signed = match os.next() {
        Some('-') => true,
        Some('+') => false,
        _ => return Err("sign".into()),
    };
    let rest = rest.trim();
    let (fo, rest) = rest
        .strip_prefix('(')
        .and_then(|r| r.split_once(')'))
        .ok_or("(factor,offset)")?;
    let (factor, offset) = fo.split_once(',').ok_or("factor,offset")?;
    let (mm, rest) = rest
        .trim()
        .strip_prefix('[')
        .and_then(|r| r.split_once(']'))
        .ok_or("[min|max]")?;
    let (min, max) = mm.split_once('|').ok_or("min|max")?;
    let (unit, receivers) = rest
        .trim()
        .strip_prefix('"')
        .and_then(|r| r.split_once('"'))
        .ok_or("unit")?;
    let num = |x: &str| x.trim().parse::<f64>().map_err(|_| format!("number {x}"));
    Ok(DbcSignal {
        name: name.to_owned(),
        start_bit: start.trim().parse().map_err(|_| "start bit")?,
        length: len.parse().map_err(|_| "length")?,
        little_endian,
        signed,
        factor: num(factor)?,
        offset: num(offset)?,
        min: num(min)?,
        max: num(max)?,
        unit: unit.to_owned(),
        receivers: receivers.trim().split(',').map(|r| r.trim().to_owned()).collect(),
    })
}
