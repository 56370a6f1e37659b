//! EMCY (0x080 + n, DLC 8): a drive's emergency: the error code (u16, CiA 301 / CiA 402 classes), the
//! error register (0x1001) and five manufacturer-specific bytes. Error code 0x0000 is "error reset or
//! no error" (the drive sends it when its error is gone).

use crate::cob::{Function, NodeId, classify, frame};
use rtd_can::CanFrame;

/// One emergency message.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Emcy {
    /// The error code (0x0000: error reset / no error).
    pub error_code: u16,
    /// The error register (object 0x1001): bit 0 generic, 1 current, 2 voltage, 3 temperature,
    /// 4 communication, 5 device profile, 7 manufacturer-specific.
    pub error_register: u8,
    /// The manufacturer-specific bytes.
    pub manufacturer: [u8; 5],
}

/// Error register bit 0: generic error (set whenever any error is present).
pub const ERROR_REGISTER_GENERIC: u8 = 0x01;

impl Emcy {
    /// The frame node `node` sends.
    #[must_use]
    pub fn encode(&self, node: NodeId) -> CanFrame {
        let [c0, c1] = self.error_code.to_le_bytes();
        let [m0, m1, m2, m3, m4] = self.manufacturer;
        frame(
            Function::Emcy.cob_id(node),
            [c0, c1, self.error_register, m0, m1, m2, m3, m4],
            8,
        )
    }

    /// The node and its emergency, `None` unless the id is 0x081..=0x0FF with 8 bytes. (CiA 301 allows
    /// no shorter EMCY; a frame of another length is not one.)
    #[must_use]
    pub fn decode(frame: &CanFrame) -> Option<(NodeId, Emcy)> {
        let (Function::Emcy, Some(node)) = classify(frame.id())? else {
            return None;
        };
        let [c0, c1, register, m0, m1, m2, m3, m4] = *frame.data() else {
            return None;
        };
        Some((
            node,
            Emcy {
                error_code: u16::from_le_bytes([c0, c1]),
                error_register: register,
                manufacturer: [m0, m1, m2, m3, m4],
            },
        ))
    }

    /// Whether this is the "error reset / no error" message.
    #[must_use]
    pub const fn is_reset(&self) -> bool {
        self.error_code == 0
    }

    /// The error code's class as CiA 301 / CiA 402 name it (by its high byte, or the whole code where
    /// the profile names it).
    #[must_use]
    pub const fn class_name(&self) -> &'static str {
        error_code_name(self.error_code)
    }
}

/// The name of an EMCY error code's class (CiA 301 Table 21 and the CiA 402 codes drives commonly send).
#[must_use]
pub const fn error_code_name(code: u16) -> &'static str {
    match code {
        0x0000 => "error reset or no error",
        0x8110 => "CAN overrun (objects lost)",
        0x8120 => "CAN in error passive mode",
        0x8130 => "life guard or heartbeat error",
        0x8140 => "recovered from bus off",
        0x8210 => "PDO not processed due to length error",
        0x8220 => "PDO length exceeded",
        0x8240 => "unexpected SYNC data length",
        0x8250 => "RPDO timeout",
        0x8611 => "following error",
        0x7305 => "incremental sensor 1 fault",
        0x2310 => "continuous over-current",
        0x3210 => "DC link over-voltage",
        0x3220 => "DC link under-voltage",
        0x4310 => "drive temperature too high",
        0x5441 => "contact 1 (safe torque off)",
        _ => match code >> 8 {
            0x10 => "generic error",
            0x20..=0x2F => "current",
            0x30..=0x3F => "voltage",
            0x40..=0x4F => "temperature",
            0x50 => "device hardware",
            0x60..=0x6F => "device software",
            0x70 => "additional modules",
            0x71..=0x7F => "motor or sensor",
            0x80..=0x8F => "monitoring",
            0x90 => "external error",
            0xF0 => "additional functions",
            0xFF => "device specific",
            _ => "unknown error class",
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn emcy_round_trips_and_names_its_class() {
        let n = NodeId::new(5).unwrap();
        let e = Emcy {
            error_code: 0x2310,
            error_register: 0x03,
            manufacturer: [1, 2, 3, 4, 5],
        };
        let f = e.encode(n);
        assert_eq!(f.to_string(), "085#1023030102030405");
        assert_eq!(Emcy::decode(&f), Some((n, e)));
        assert_eq!(e.class_name(), "continuous over-current");
        assert_eq!(error_code_name(0x2399), "current");
        assert!(Emcy::default().is_reset());
        assert_eq!(Emcy::decode(&CanFrame::new(0x85, &[0; 7]).unwrap()), None);
        assert_eq!(Emcy::decode(&CanFrame::new(0x80, &[0; 8]).unwrap()), None);
    }
}
