//! Commands over iceoryx2 request-response: client → IPC thread → RT ring → fake RT → reply.

mod ipc_support;

use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use ipc_support::{daemon, daemon_manual, unique_config};
use rtd::ipc::{self, Client, IpcError, RingCapacities};
use rtd_ipc_types::{
    CommandField, CommandReply, CommandRequest, JointCommand, JointMode, MoveTarget, RejectReason,
    SCHEMA_VERSION,
};

const T: Duration = Duration::from_secs(2);

#[test]
fn commands_get_the_rt_threads_typed_replies() {
    let config = unique_config("cmd");
    let (handle, rt) = daemon(&config, 2);
    let client = Client::connect(&config).unwrap();

    let move_abs = JointCommand::move_to(MoveTarget::Absolute(1.0), 0.0, 0.0);
    let r = client.command(&CommandRequest::new(0, move_abs), T).unwrap();
    assert_eq!(
        r.outcome(),
        Err(RejectReason::WrongMode {
            mode: JointMode::Disabled
        })
    );
    assert_eq!(r.to_string(), "joint 0: rejected: not allowed in mode disabled");

    assert_eq!(
        client
            .command(&CommandRequest::new(0, JointCommand::enable()), T)
            .unwrap()
            .outcome(),
        Ok(())
    );
    let r = client.command(&CommandRequest::new(0, move_abs), T).unwrap();
    assert_eq!(r.outcome(), Err(RejectReason::NotHomed));
    assert_eq!(
        client
            .command(&CommandRequest::new(0, JointCommand::set_zero(0.0)), T)
            .unwrap()
            .outcome(),
        Ok(())
    );
    let r = client.command(&CommandRequest::new(1, move_abs), T).unwrap();
    assert_eq!((r.joint(), r.outcome()), (1, Ok(())));
    assert_eq!(rt.shared.commands_seen.load(Ordering::SeqCst), 5);

    let report = handle.shutdown().unwrap();
    assert_eq!(report.commands.forwarded, 5);
    assert_eq!(report.commands.timed_out, 0);
}

#[test]
fn bad_payloads_are_rejected_with_reasons_before_the_rt_thread() {
    let config = unique_config("bad");
    let (handle, rt) = daemon(&config, 2);
    let client = Client::connect(&config).unwrap();
    let cases = [
        (
            CommandRequest::new(2, JointCommand::enable()),
            RejectReason::UnknownJoint {
                joint: 2,
                joint_count: 2,
            },
        ),
        (
            CommandRequest {
                schema_version: SCHEMA_VERSION + 1,
                ..CommandRequest::new(0, JointCommand::enable())
            },
            RejectReason::SchemaMismatch {
                expected: SCHEMA_VERSION,
                got: SCHEMA_VERSION + 1,
            },
        ),
        (
            CommandRequest::new(
                0,
                JointCommand {
                    kind: 0x7F,
                    ..JointCommand::enable()
                },
            ),
            RejectReason::UnknownCommand { kind: 0x7F },
        ),
        (
            CommandRequest::new(0, JointCommand::jog(0.5, 0.0, 0)),
            RejectReason::InvalidArgument {
                field: CommandField::Timeout,
                value: 0.0,
            },
        ),
        (
            CommandRequest::new(0, JointCommand::move_to(MoveTarget::Relative(1.0), -2.0, 0.0)),
            RejectReason::InvalidArgument {
                field: CommandField::Velocity,
                value: -2.0,
            },
        ),
        (
            CommandRequest {
                reserved: [1, 0],
                ..CommandRequest::new(0, JointCommand::enable())
            },
            RejectReason::InvalidArgument {
                field: CommandField::Reserved,
                value: 1.0,
            },
        ),
    ];
    for (req, want) in cases {
        let reply = client.command(&req, T).unwrap();
        assert_eq!(reply.outcome(), Err(want), "{req:?}");
    }
    assert_eq!(
        rt.shared.commands_seen.load(Ordering::SeqCst),
        0,
        "bad requests reached the RT thread"
    );
    let report = handle.shutdown().unwrap();
    assert_eq!(report.commands.rejected_invalid, 6);
}

#[test]
fn an_rt_thread_that_does_not_answer_gives_a_timeout_reply() {
    let mut config = unique_config("tmo");
    config.command_timeout = Duration::from_millis(50);
    let (handle, rt) = daemon(&config, 1);
    rt.shared.answering.store(false, Ordering::SeqCst);
    let client = Client::connect(&config).unwrap();
    let t0 = Instant::now();
    let reply = client
        .command(&CommandRequest::new(0, JointCommand::enable()), T)
        .unwrap();
    assert_eq!(reply.outcome(), Err(RejectReason::Timeout));
    assert!(
        t0.elapsed() < T,
        "the daemon-side timeout answered, not the client's"
    );
    // A reply arriving later is dropped, and the next command works again.
    rt.shared.answering.store(true, Ordering::SeqCst);
    let reply = client
        .command(&CommandRequest::new(0, JointCommand::enable()), T)
        .unwrap();
    assert_eq!(reply.outcome(), Ok(()));
    let report = handle.shutdown().unwrap();
    assert_eq!(report.commands.timed_out, 1);
    assert_eq!(report.commands.unmatched_replies, 1);
}

#[test]
fn a_full_command_ring_is_queue_full() {
    let config = unique_config("full");
    // Nobody pops the command ring of capacity 1.
    let (handle, mut rt) = daemon_manual(
        &config,
        1,
        &RingCapacities {
            commands: 1,
            ..RingCapacities::default()
        },
    );
    let other = Client::connect(&config).unwrap();
    std::thread::scope(|s| {
        // The first request occupies the ring. Clients are !Send (iceoryx2 ipc ports), so this one is
        // created in its thread.
        let first = s.spawn(|| {
            let client = Client::connect(&config).unwrap();
            client
                .command(&CommandRequest::new(0, JointCommand::enable()), T)
                .unwrap()
        });
        let t0 = Instant::now();
        while rt.commands_queued() == 0 {
            assert!(t0.elapsed() < T, "the first request never reached the ring");
            std::thread::sleep(Duration::from_millis(1));
        }
        let second = other
            .command(&CommandRequest::new(0, JointCommand::enable()), T)
            .unwrap();
        assert_eq!(second.outcome(), Err(RejectReason::QueueFull));
        // Now the "RT thread" answers the first one.
        let ticket = rt.pop_command().unwrap();
        assert!(rt.push_reply(ticket.id, CommandReply::accepted(0)));
        assert_eq!(first.join().unwrap().outcome(), Ok(()));
    });
    handle.shutdown().unwrap();
}

#[test]
fn a_second_daemon_on_the_same_instance_is_refused() {
    let config = unique_config("dup");
    let (handle, _rt) = daemon(&config, 1);
    let (_rt2, rings) = ipc::rings(&RingCapacities::default()).unwrap();
    match ipc::start(&config, &ipc_support::info(1), rings) {
        Err(IpcError::AlreadyRunning { instance, .. }) => assert_eq!(instance, config.instance()),
        other => panic!("expected AlreadyRunning, got {other:?}"),
    }
    // Other instances are independent.
    let other = unique_config("dup");
    let (handle2, _rt3) = daemon(&other, 1);
    handle2.shutdown().unwrap();
    handle.shutdown().unwrap();
}
