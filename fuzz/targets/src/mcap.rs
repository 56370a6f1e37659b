//! rtd-log's MCAP reader (`rtd_log::reader`) on damaged recordings: it never panics; its two walks agree
//! (`info` counts exactly the state messages `for_each_state` yields); a truncated recording reads as a
//! prefix of the original (never a sample that was not recorded, never a clean file); a corrupted one yields
//! only samples the recorder wrote, in order.
//!
//! Input: a mode byte. Even: the rest is the file. Odd: the reference recording ([`reference`], written by
//! rtd-log's own `RecordingWriter`), cut at a u32 offset, then damaged by up to 16 (u32 offset, xor byte)
//! pairs.

use std::collections::BTreeMap;
use std::path::Path;
use std::sync::OnceLock;

use rtd_ipc_types::{DaemonStats, FaultBits, JointMode, MotionKind, StateSample};
use rtd_log::reader::{FileInfo, ReadError, Recording};
use rtd_log::schema::StateRecord;
use rtd_log::writer::{RecordingWriter, Rotation};

use crate::input::Input;

/// The reference recording, its `info` and its state messages.
#[derive(Debug)]
pub struct Reference {
    /// The file's bytes.
    pub bytes: Vec<u8>,
    /// What the reader reports for it whole.
    pub info: FileInfo,
    /// Its state messages, in order.
    pub states: Vec<StateRecord>,
}

/// Samples 1..=300 of a two-joint move (without 120..=122), a statistics snapshot every 100 samples and
/// a flush (so a chunk) every 60, closed cleanly: a small recording with every record kind rtd-log writes.
fn write_reference(path: &Path) {
    let mut meta = BTreeMap::new();
    meta.insert("instance".to_owned(), "fuzz".to_owned());
    meta.insert("period_ns".to_owned(), "1000000".to_owned());
    meta.insert("joint_count".to_owned(), "2".to_owned());
    let names = vec!["wrist".to_owned(), "elbow".to_owned()];
    let mut w =
        RecordingWriter::create(path, Rotation::default(), meta, names).expect("create the reference");
    for seq in (1..=300u64).filter(|s| !(120..=122).contains(s)) {
        let mut s = StateSample::ZERO;
        s.seq = seq;
        s.t_ns = 5_000_000_000 + seq * 1_000_000;
        s.lateness_ns = 10_000 + seq % 13;
        s.joint_count = 2;
        let t_ns = s.t_ns;
        for (i, j) in s.joints_mut().iter_mut().enumerate() {
            let x = seq as f64 * 1e-2 + i as f64;
            j.seq = seq;
            j.t_ns = t_ns;
            j.position_rad = x.sin();
            j.setpoint_position_rad = x.sin() + 1e-3;
            j.iq_command_a = 0.3 * x.cos();
            j.set_mode(JointMode::Enabled);
            j.set_motion(MotionKind::Move);
            j.set_homed(true);
            if seq == 250 && i == 1 {
                j.faults = FaultBits::FOLLOWING_ERROR;
            }
        }
        w.write_state(&s).expect("write a state");
        if seq % 100 == 0 {
            let mut st = DaemonStats::ZERO;
            st.seq = seq / 100;
            st.cycles = seq;
            st.joint_count = 2;
            w.write_stats(&st).expect("write stats");
        }
        if seq % 60 == 0 {
            w.flush().expect("flush");
        }
    }
    w.finish().expect("finish the reference");
}

/// The reference recording, written once per process.
pub fn reference() -> &'static Reference {
    static REF: OnceLock<Reference> = OnceLock::new();
    REF.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("rtd-fuzz-mcap-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        let path = dir.join("reference.mcap");
        write_reference(&path);
        let bytes = std::fs::read(&path).expect("read the reference");
        let _ = std::fs::remove_dir_all(&dir);
        let rec = Recording::from_bytes(Path::new("reference.mcap"), bytes.clone()).expect("MCAP");
        let info = rec.info().expect("the reference reads");
        assert!(info.clean, "the reference is closed cleanly");
        let mut states = Vec::new();
        rec.for_each_state(|s| {
            states.push(s.clone());
            Ok(())
        })
        .expect("the reference's states read");
        Reference { bytes, info, states }
    })
}

/// The fuzz target `mcap_reader`.
pub fn mcap_reader(data: &[u8]) {
    let mut input = Input::new(data);
    if input.u8().is_multiple_of(2) {
        let states = read(input.rest().to_vec());
        drop(states);
        return;
    }
    let r = reference();
    let cut = input.u32() as usize % (r.bytes.len() + 1);
    let mut bytes = r.bytes[..cut].to_vec();
    let mut damaged = false;
    for _ in 0..16 {
        if input.is_empty() || bytes.is_empty() {
            break;
        }
        let at = input.u32() as usize % bytes.len();
        let xor = input.u8();
        damaged |= xor != 0;
        bytes[at] ^= xor;
    }
    let Some((info, states)) = read(bytes) else { return };
    // Only what was recorded, in order, and no more of it.
    assert!(
        states.len() <= r.states.len(),
        "{} states read from a file of {}",
        states.len(),
        r.states.len()
    );
    for (i, (got, want)) in states.iter().zip(&r.states).enumerate() {
        assert_eq!(
            got, want,
            "state message {i} reads otherwise than it was recorded (cut {cut}, damaged {damaged})"
        );
    }
    if !damaged {
        if cut == r.bytes.len() {
            assert_eq!(
                info,
                FileInfo {
                    path: info.path.clone(),
                    ..r.info.clone()
                },
                "the whole file reads otherwise"
            );
        } else {
            assert!(
                !info.clean,
                "a file cut at {cut} of {} bytes reads as cleanly closed",
                r.bytes.len()
            );
        }
    }
}

/// Read `bytes` both ways and check they agree; the info and the states if the file is an rtd recording.
fn read(bytes: Vec<u8>) -> Option<(FileInfo, Vec<StateRecord>)> {
    let len = bytes.len();
    let magic = bytes.starts_with(mcap::MAGIC);
    let rec = match Recording::from_bytes(Path::new("fuzz.mcap"), bytes) {
        Ok(rec) => rec,
        Err(ReadError::NotMcap { .. }) => {
            assert!(!magic, "a file with MCAP's magic refused as not MCAP");
            return None;
        }
        Err(e) => panic!("from_bytes: {e}"),
    };
    assert!(magic, "a file without MCAP's magic opened");
    let info = rec.info();
    let mut states = Vec::new();
    let walked = rec.for_each_state(|s| {
        states.push(s.clone());
        Ok(())
    });
    let info = match (info, walked) {
        (Ok(info), Ok(())) => info,
        (Err(a), Err(b)) => {
            assert!(
                !a.to_string().is_empty() && !b.to_string().is_empty(),
                "an error without a message"
            );
            return None;
        }
        // A message that does not decode stops `info` and `for_each_state` alike; anything else stops neither.
        (a, b) => panic!(
            "info and for_each_state disagree: {:?} vs {:?}",
            a.map(|i| i.states),
            b
        ),
    };
    assert_eq!(info.bytes, len as u64, "size");
    assert_eq!(
        info.states.samples,
        states.len() as u64,
        "info counts other states than for_each_state yields"
    );
    if info.clean {
        assert!(
            info.tail_error.is_none(),
            "a clean file with a tail error: {:?}",
            info.tail_error
        );
    }
    if let Some((a, b)) = info.time_range_ns {
        assert!(a <= b, "time range {a}..{b}");
    }
    let d = info.duration_s();
    assert!(d.is_finite() && d >= 0.0, "duration {d}");

    Some((info, states))
}
