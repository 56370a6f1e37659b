//! The homing state file (`rtd::persist`): loading any bytes never panics; a file that loads has finite
//! offsets, saves and loads back to the same records, and restores into the engine's position tracker to a
//! finite position that re-records as stored; one that does not load gets an error that says why.
//!
//! Input: the file's bytes, written to a file in a private temporary directory (the loader reads a path).

use std::path::PathBuf;
use std::sync::OnceLock;

use rtd::engine::PositionTracker;
use rtd::persist::{self, PersistError};

/// A directory of this process for the input and the re-saved file.
fn dir() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = std::env::temp_dir().join(format!("rtd-fuzz-state-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("temp dir for the state-file target");
        d
    })
}

/// The instance the loader is asked for (a file of another instance is refused with its name).
const INSTANCE: &str = "default";

/// The fuzz target `state_file`.
pub fn state_file(data: &[u8]) {
    let path = dir().join("state.toml");
    std::fs::write(&path, data).expect("write the input");
    let records = match persist::load(&path, INSTANCE) {
        Ok(r) => r,
        Err(PersistError::Format { message, .. }) => {
            assert!(!message.is_empty(), "a format error without a reason");
            return;
        }
        Err(PersistError::OtherInstance { stored, instance, .. }) => {
            assert_eq!(instance, INSTANCE);
            assert_ne!(
                stored, INSTANCE,
                "refused as another instance's although it names this one"
            );
            return;
        }
        Err(PersistError::Io { source, .. }) => {
            // The only I/O error a readable file gives: bytes that are not UTF-8.
            assert_eq!(
                source.kind(),
                std::io::ErrorKind::InvalidData,
                "unexpected I/O error: {source}"
            );
            return;
        }
    };
    let again = dir().join("again.toml");
    persist::save(&again, INSTANCE, &records).unwrap_or_else(|e| panic!("loaded records do not save: {e}"));
    let back = persist::load(&again, INSTANCE).unwrap_or_else(|e| panic!("saved records do not load: {e}"));
    assert_eq!(back, records, "save then load changed the records");
    for (name, stored) in &records {
        let record = &stored.record;
        assert_eq!(
            &stored.identity.name, name,
            "a record keyed by another joint's name"
        );
        assert!(
            record.offset_rad.is_finite(),
            "joint {name}: non-finite offset loaded"
        );
        // The paper wrist's gear ratio and no mounting offset; the live angle agrees with the stored one.
        let mut tracker = PositionTracker::new(80.0, 0.0);
        assert!(tracker.restore(*record, 0), "a fresh tracker refuses a record");
        tracker.update(record.motor_angle_raw);
        assert!(
            tracker.is_homed(),
            "joint {name}: an agreeing record does not restore"
        );
        let p = tracker.position_rad().expect("a sample was given");
        assert!(p.is_finite(), "joint {name}: {record:?} restores to position {p}");
        // Turn counts beyond what 64 bits of resolver counts hold saturate instead of wrapping.
        if record.turns.unsigned_abs() < 1 << 46 {
            assert_eq!(
                tracker.record(),
                Some(*record),
                "joint {name}: restored homing re-records otherwise"
            );
        }
    }
}
