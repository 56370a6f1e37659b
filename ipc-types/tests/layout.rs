//! Pins sizes, alignments, field offsets and type names of every shared-memory message.
//!
//! A failure here means the wire layout changed: bump `SCHEMA_VERSION` and the `.vN` of the changed type
//! names, then update the pins. Offsets of private fields are pinned by unit tests next to them.
#![allow(unsafe_code)] // only to call `ZeroCopySend::type_name`, an `unsafe fn` without preconditions for callers

use core::mem::{align_of, offset_of, size_of};

use iceoryx2::prelude::ZeroCopySend;
use rtd_ipc_types::*;

fn type_name<T: ZeroCopySend>() -> &'static str {
    // SAFETY: `type_name` is unsafe to *implement* (the layout promise); calling it only reads a &'static str.
    unsafe { <T as ZeroCopySend>::type_name() }
}

#[test]
fn schema_version_and_capacities() {
    assert_eq!(SCHEMA_VERSION, 3);
    assert_eq!(MAX_JOINTS, 64);
    assert_eq!(MAX_BUSES, 8);
    assert_eq!(stats::HISTOGRAM_BUCKETS, 194);
}

#[test]
fn type_names_are_versioned_and_stable() {
    assert_eq!(type_name::<JointState>(), "rtd.JointState.v1");
    assert_eq!(type_name::<StateSample>(), "rtd.StateSample.v1");
    assert_eq!(type_name::<JointCommand>(), "rtd.JointCommand.v1");
    assert_eq!(type_name::<CommandRequest>(), "rtd.CommandRequest.v2");
    assert_eq!(type_name::<CommandReply>(), "rtd.CommandReply.v1");
    assert_eq!(type_name::<DaemonInfo>(), "rtd.DaemonInfo.v1");
    assert_eq!(type_name::<JointInfo>(), "rtd.JointInfo.v1");
    assert_eq!(type_name::<DaemonStats>(), "rtd.DaemonStats.v3");
    assert_eq!(type_name::<LatencyHistogram>(), "rtd.LatencyHistogram.v1");
    assert_eq!(type_name::<BusCounters>(), "rtd.BusCounters.v2");
    assert_eq!(type_name::<JointCanCounters>(), "rtd.JointCanCounters.v2");
    assert_eq!(type_name::<SetpointSample>(), "rtd.SetpointSample.v1");
    assert_eq!(type_name::<JointSetpoint>(), "rtd.JointSetpoint.v1");
    assert_eq!(type_name::<FaultBits>(), "rtd.FaultBits.v1");
    assert_eq!(type_name::<WarningBits>(), "rtd.WarningBits.v1");
}

#[test]
fn joint_state_layout() {
    assert_eq!((size_of::<JointState>(), align_of::<JointState>()), (88, 8));
    assert_eq!(offset_of!(JointState, seq), 0);
    assert_eq!(offset_of!(JointState, t_ns), 8);
    assert_eq!(offset_of!(JointState, position_rad), 16);
    assert_eq!(offset_of!(JointState, velocity_rad_s), 24);
    assert_eq!(offset_of!(JointState, setpoint_position_rad), 32);
    assert_eq!(offset_of!(JointState, setpoint_velocity_rad_s), 40);
    assert_eq!(offset_of!(JointState, iq_command_a), 48);
    assert_eq!(offset_of!(JointState, iq_measured_a), 56);
    assert_eq!(offset_of!(JointState, following_error_rad), 64);
    assert_eq!(offset_of!(JointState, faults), 72);
    assert_eq!(offset_of!(JointState, warnings), 76);
    // The drive's EMCY sits in bytes 83..86, which were reserved (zero): a v1 reader ignores it.
    let mut s = JointState::ZERO;
    s.set_drive_emcy(Some((0x2310, 3)));
    assert_eq!(s.drive_emcy(), Some((0x2310, 3)));
    s.set_drive_emcy(None);
    assert_eq!(s, JointState::ZERO);
    assert_eq!((size_of::<FaultBits>(), size_of::<WarningBits>()), (4, 4));
}

#[test]
fn state_sample_layout() {
    assert_eq!((size_of::<StateSample>(), align_of::<StateSample>()), (5680, 8));
    assert_eq!(offset_of!(StateSample, seq), 0);
    assert_eq!(offset_of!(StateSample, t_ns), 8);
    assert_eq!(offset_of!(StateSample, lateness_ns), 16);
    assert_eq!(offset_of!(StateSample, busy_ns), 24);
    assert_eq!(offset_of!(StateSample, overruns), 32);
    assert_eq!(offset_of!(StateSample, joint_count), 40);
    assert_eq!(offset_of!(StateSample, joints), 48);
}

#[test]
fn command_layout() {
    assert_eq!((size_of::<JointCommand>(), align_of::<JointCommand>()), (32, 8));
    assert_eq!(offset_of!(JointCommand, kind), 0);
    assert_eq!(offset_of!(JointCommand, flags), 1);
    assert_eq!(offset_of!(JointCommand, reserved), 2);
    assert_eq!(offset_of!(JointCommand, timeout_ms), 4);
    assert_eq!(offset_of!(JointCommand, position_rad), 8);
    assert_eq!(offset_of!(JointCommand, velocity_rad_s), 16);
    assert_eq!(offset_of!(JointCommand, acceleration_rad_s2), 24);
    assert_eq!(
        (size_of::<CommandRequest>(), align_of::<CommandRequest>()),
        (48, 8)
    );
    assert_eq!(offset_of!(CommandRequest, schema_version), 0);
    assert_eq!(offset_of!(CommandRequest, joint), 4);
    assert_eq!(offset_of!(CommandRequest, reserved), 6);
    assert_eq!(offset_of!(CommandRequest, client_id), 8);
    assert_eq!(offset_of!(CommandRequest, command), 16);
    assert_eq!((size_of::<CommandReply>(), align_of::<CommandReply>()), (40, 8));
    // Kind codes are wire values.
    let kinds = [
        (CommandKind::Enable, 1u8),
        (CommandKind::Disable, 2),
        (CommandKind::QuickStop, 3),
        (CommandKind::ClearFaults, 4),
        (CommandKind::MoveTo, 5),
        (CommandKind::Jog, 6),
        (CommandKind::SetZero, 7),
        (CommandKind::Stream, 8),
        (CommandKind::StreamClaim, 9),
        (CommandKind::StreamRelease, 10),
    ];
    for (k, v) in kinds {
        assert_eq!(k as u8, v);
        assert_eq!(CommandKind::try_from(v), Ok(k));
    }
    assert_eq!(
        [
            JointMode::Disabled,
            JointMode::Enabled,
            JointMode::QuickStop,
            JointMode::Fault
        ]
        .map(|m| m as u8),
        [0, 1, 2, 3]
    );
}

#[test]
fn info_layout() {
    assert_eq!((size_of::<JointInfo>(), align_of::<JointInfo>()), (96, 8));
    assert_eq!(offset_of!(JointInfo, name), 0);
    assert_eq!(offset_of!(JointInfo, bus), 32);
    assert_eq!(offset_of!(JointInfo, resolver_node), 33);
    assert_eq!(offset_of!(JointInfo, motor_node), 34);
    assert_eq!(offset_of!(JointInfo, gear_ratio), 40);
    assert_eq!(offset_of!(JointInfo, position_min_rad), 48);
    assert_eq!(offset_of!(JointInfo, position_max_rad), 56);
    assert_eq!(offset_of!(JointInfo, velocity_max_rad_s), 64);
    assert_eq!(offset_of!(JointInfo, acceleration_max_rad_s2), 72);
    assert_eq!(offset_of!(JointInfo, current_max_a), 80);
    assert_eq!(offset_of!(JointInfo, following_error_min_rad), 88);
    assert_eq!((size_of::<DaemonInfo>(), align_of::<DaemonInfo>()), (6304, 8));
    assert_eq!(offset_of!(DaemonInfo, schema_version), 0);
    assert_eq!(offset_of!(DaemonInfo, pid), 4);
    assert_eq!(offset_of!(DaemonInfo, period_ns), 8);
    assert_eq!(offset_of!(DaemonInfo, start_t_ns), 16);
    assert_eq!(offset_of!(DaemonInfo, joint_count), 24);
    assert_eq!(offset_of!(DaemonInfo, bus_count), 26);
    assert_eq!(offset_of!(DaemonInfo, bus_names), 32);
    assert_eq!(offset_of!(DaemonInfo, joints), 160);
}

#[test]
fn stats_layout() {
    assert_eq!(
        (size_of::<LatencyHistogram>(), align_of::<LatencyHistogram>()),
        (1584, 8)
    );
    assert_eq!(offset_of!(LatencyHistogram, count), 0);
    assert_eq!(offset_of!(LatencyHistogram, sum_ns), 8);
    assert_eq!(offset_of!(LatencyHistogram, min_ns), 16);
    assert_eq!(offset_of!(LatencyHistogram, max_ns), 24);
    assert_eq!(offset_of!(LatencyHistogram, buckets), 32);
    assert_eq!(size_of::<BusCounters>(), 112);
    assert_eq!(size_of::<JointCanCounters>(), 80);
    assert_eq!(
        (size_of::<DaemonStats>(), align_of::<DaemonStats>()),
        (8336 + 3 * 8 + 8 * 56 + 64 * 32, 8)
    );
    assert_eq!(offset_of!(DaemonStats, seq), 0);
    assert_eq!(offset_of!(DaemonStats, t_ns), 8);
    assert_eq!(offset_of!(DaemonStats, cycles), 16);
    assert_eq!(offset_of!(DaemonStats, overruns), 24);
    assert_eq!(offset_of!(DaemonStats, skipped_periods), 32);
    assert_eq!(offset_of!(DaemonStats, state_drops), 40);
    assert_eq!(offset_of!(DaemonStats, commands), 48);
    assert_eq!(offset_of!(DaemonStats, stop_events), 56);
    assert_eq!(offset_of!(DaemonStats, rt_heap_allocations), 64);
    assert_eq!(offset_of!(DaemonStats, rt_pool_high_water), 72);
    assert_eq!(offset_of!(DaemonStats, joint_count), 80);
    assert_eq!(offset_of!(DaemonStats, bus_count), 82);
    assert_eq!(offset_of!(DaemonStats, period), 88);
    assert_eq!(offset_of!(DaemonStats, lateness), 88 + 1584);
    assert_eq!(offset_of!(DaemonStats, busy), 88 + 2 * 1584);
    assert_eq!(offset_of!(DaemonStats, buses), 88 + 3 * 1584);
    assert_eq!(offset_of!(DaemonStats, joints), 88 + 3 * 1584 + 8 * 112);
}

#[test]
fn setpoint_layout() {
    assert_eq!((size_of::<JointSetpoint>(), align_of::<JointSetpoint>()), (32, 8));
    assert_eq!(offset_of!(JointSetpoint, position_rad), 0);
    assert_eq!(offset_of!(JointSetpoint, velocity_rad_s), 8);
    assert_eq!(offset_of!(JointSetpoint, acceleration_rad_s2), 16);
    assert_eq!(offset_of!(JointSetpoint, torque_ff_nm), 24);
    assert_eq!(
        (size_of::<SetpointSample>(), align_of::<SetpointSample>()),
        (2088, 8)
    );
    assert_eq!(offset_of!(SetpointSample, schema_version), 0);
    assert_eq!(offset_of!(SetpointSample, timeout_ms), 4);
    assert_eq!(offset_of!(SetpointSample, client_id), 8);
    assert_eq!(offset_of!(SetpointSample, answers_seq), 16);
    assert_eq!(offset_of!(SetpointSample, planner_seq), 24);
    assert_eq!(offset_of!(SetpointSample, joint_mask), 32);
    assert_eq!(offset_of!(SetpointSample, joints), 40);
    let quick = StopEvent {
        target: StopTarget::All,
        action: StopAction::QuickStop,
    };
    assert_eq!(quick.to_event_id(), 0x01FF);
}
