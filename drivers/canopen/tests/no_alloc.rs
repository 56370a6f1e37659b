//! The cyclic parts allocate nothing: 10 000 cycles of master and drive over rtd's PDO map (SYNC,
//! TPDO1/2 decode, the power state machines, RPDO1 encode/decode, heartbeat consumer, EMCY decode,
//! the any-frame decoder), counted by the counting allocator.

use rtd_canopen::cia402::drive::PowerStateMachine;
use rtd_canopen::cia402::master::{PowerMaster, Want};
use rtd_canopen::cia402::process::{Rpdo1, Target, Tpdo1, Tpdo2};
use rtd_canopen::cia402::{Mode, State};
use rtd_canopen::emcy::Emcy;
use rtd_canopen::heartbeat::{self, HeartbeatConsumer, HeartbeatStatus};
use rtd_canopen::nmt::NmtState;
use rtd_canopen::{NodeId, message, sync};
use rtd_time::Nanos;

#[global_allocator]
static GLOBAL: rtd_alloc_count::CountingAllocator = rtd_alloc_count::CountingAllocator;

#[test]
fn ten_thousand_cycles_allocate_nothing() {
    let node = NodeId::new(5).unwrap();
    let mut drive = PowerStateMachine::new();
    let mut master = PowerMaster::new();
    let mut hb = HeartbeatConsumer::new(node, Nanos::from_millis(25));
    let mut decoded = 0usize;
    let (enabled, counted) = rtd_alloc_count::count(|| {
        let mut enabled = 0;
        for k in 0..10_000u64 {
            let now = Nanos::from_micros(k * 1000);
            for f in [sync::encode(None), heartbeat::encode(node, NmtState::Operational)] {
                decoded += usize::from(message::decode(&f).is_ok());
                hb.handle_frame(now, &f);
            }
            let t1 = Tpdo1 {
                statusword: drive.statusword(),
                position: k as i32,
                torque: 0,
            }
            .encode(node);
            let t2 = Tpdo2 {
                velocity: 1,
                mode_display: 10,
            }
            .encode(node);
            let (_, fb) = Tpdo1::decode(&t1).unwrap();
            let _ = Tpdo2::decode(&t2).unwrap();
            let state = State::from_statusword(fb.statusword).unwrap();
            let want = if k % 1000 == 999 {
                Want::FaultReset
            } else {
                Want::Enabled
            };
            let cw = master.next(state, want);
            let rpdo = Rpdo1 {
                controlword: cw,
                target: Target::Torque((k % 100) as i16),
            }
            .encode(node);
            let (_, cmd) = Rpdo1::decode(&rpdo, Mode::CyclicSyncTorque).unwrap();
            drive.apply(cmd.controlword);
            if k % 1000 == 900 {
                drive.fault();
                let e = Emcy {
                    error_code: 0x2310,
                    error_register: 3,
                    manufacturer: [0; 5],
                }
                .encode(node);
                decoded += usize::from(Emcy::decode(&e).is_some());
            }
            enabled += usize::from(drive.state() == State::OperationEnabled);
            assert!(matches!(hb.check(now), HeartbeatStatus::Alive(_)));
        }
        enabled
    });
    assert!(rtd_alloc_count::is_installed());
    assert_eq!(counted.allocations, 0, "{counted:?}");
    assert!(
        enabled > 8_500,
        "the drive was enabled in {enabled} of 10 000 cycles"
    );
    assert_eq!(decoded, 20_000 + 10);
}
