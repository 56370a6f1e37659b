use super::client::{SdoClient, SdoErrorKind, SdoProgress};
use super::server::{ObjectDictionary, SdoServer};
use super::*;
use rtd_time::Nanos;
use std::collections::BTreeMap;

/// A dictionary of byte values; 0x2000:00 is read-only.
#[derive(Default)]
struct Od(BTreeMap<Addr, Vec<u8>>);

impl ObjectDictionary for Od {
    fn read(&mut self, addr: Addr, out: &mut [u8]) -> Result<usize, AbortCode> {
        let v = self.0.get(&addr).ok_or(AbortCode::NO_OBJECT)?;
        out.get_mut(..v.len())
            .ok_or(AbortCode::OUT_OF_MEMORY)?
            .copy_from_slice(v);
        Ok(v.len())
    }
    fn write(&mut self, addr: Addr, data: &[u8]) -> Result<(), AbortCode> {
        if addr == Addr::new(0x2000, 0) {
            return Err(AbortCode::READ_ONLY);
        }
        self.0.insert(addr, data.to_vec());
        Ok(())
    }
}

fn node() -> NodeId {
    NodeId::new(5).unwrap()
}

/// Runs a transfer between client and server until it ends; returns the outcome and the frame count.
fn run(client: &mut SdoClient, server: &mut SdoServer, od: &mut Od, first: CanFrame) -> (SdoProgress, usize) {
    let mut frame = first;
    let mut frames = 1;
    loop {
        let Some(answer) = server.handle_frame(od, &frame) else {
            panic!("no answer to {frame}")
        };
        frames += 1;
        match client.handle_frame(Nanos::ZERO, &answer) {
            SdoProgress::Send(next) => {
                frame = next;
                frames += 1;
            }
            done => return (done, frames),
        }
    }
}

#[test]
fn expedited_frames_are_the_standard_bytes() {
    let a = Addr::new(0x6060, 0);
    let f = SdoRequest::DownloadExpedited(a, Chunk::from_slice(&[10])).encode(node());
    assert_eq!(f.to_string(), "605#2F6060000A000000");
    let f = SdoRequest::DownloadExpedited(Addr::new(0x1017, 0), Chunk::from_slice(&[100, 0])).encode(node());
    assert_eq!(f.to_string(), "605#2B17100064000000");
    let f = SdoRequest::UploadInitiate(Addr::new(0x1000, 0)).encode(node());
    assert_eq!(f.to_string(), "605#4000100000000000");
    let f = SdoResponse::Abort(a, AbortCode::NO_OBJECT).encode(node());
    assert_eq!(f.to_string(), "585#8060600000000206");
    assert_eq!(
        SdoResponse::decode(&f),
        Some((node(), SdoResponse::Abort(a, AbortCode::NO_OBJECT)))
    );
    let f = SdoResponse::UploadExpedited(Addr::new(0x1000, 0), Chunk::from_slice(&[0x92, 1, 2, 0]))
        .encode(node());
    assert_eq!(f.to_string(), "585#4300100092010200");
}

#[test]
fn expedited_and_segmented_both_ways() {
    let mut od = Od::default();
    let mut server = SdoServer::new(node());
    let mut client = SdoClient::new(node(), Nanos::from_millis(100));
    for len in [1usize, 2, 3, 4, 5, 7, 8, 13, 14, 100, 256] {
        let value: Vec<u8> = (0..len).map(|i| (i * 7 + len) as u8).collect();
        let a = Addr::new(0x2001, len as u8);
        let first = client.download(Nanos::ZERO, a, &value).unwrap();
        let (outcome, frames) = run(&mut client, &mut server, &mut od, first);
        assert_eq!(outcome, SdoProgress::Downloaded, "len {len}");
        let segments = if len <= 4 { 0 } else { len.div_ceil(7) };
        assert_eq!(frames, 2 + 2 * segments, "len {len}");
        assert_eq!(od.0[&a], value);
        let first = client.upload(Nanos::ZERO, a).unwrap();
        let (outcome, _) = run(&mut client, &mut server, &mut od, first);
        assert_eq!(outcome, SdoProgress::Uploaded);
        assert_eq!(client.uploaded(), &value[..], "len {len}");
    }
    assert_eq!(
        client
            .download(Nanos::ZERO, Addr::new(0x2001, 0), &[0; 257])
            .unwrap_err()
            .kind,
        SdoErrorKind::Busy
    );
}

#[test]
fn aborts_carry_their_codes_and_timeouts_abort() {
    let mut od = Od::default();
    let mut server = SdoServer::new(node());
    let mut client = SdoClient::new(node(), Nanos::from_millis(100));
    let first = client.upload(Nanos::ZERO, Addr::new(0x3000, 1)).unwrap();
    let (outcome, _) = run(&mut client, &mut server, &mut od, first);
    let SdoProgress::Failed(e, None) = outcome else {
        panic!("{outcome:?}")
    };
    assert_eq!(e.kind, SdoErrorKind::Aborted(AbortCode::NO_OBJECT));
    assert_eq!(
        e.to_string(),
        "node 5: SDO read of 0x3000:01 (an object rtd does not name) aborted by the drive: 0x06020000 (object does not exist in the object dictionary)"
    );
    let first = client.download(Nanos::ZERO, Addr::new(0x2000, 0), &[1]).unwrap();
    let (outcome, _) = run(&mut client, &mut server, &mut od, first);
    assert!(
        matches!(outcome, SdoProgress::Failed(e, None) if e.kind == SdoErrorKind::Aborted(AbortCode::READ_ONLY) && e.write)
    );

    client
        .download(Nanos::from_millis(10), Addr::new(0x6060, 0), &[10])
        .unwrap();
    assert_eq!(client.check_timeout(Nanos::from_millis(109)), None);
    let (e, abort) = client.check_timeout(Nanos::from_millis(110)).unwrap();
    assert_eq!(e.kind, SdoErrorKind::Timeout);
    assert_eq!(abort.to_string(), "605#8060600000000405");
    assert_eq!(
        e.to_string(),
        "node 5: SDO write of 0x6060:00 (modes of operation) got no answer in time"
    );
    assert!(!client.busy());
}

#[test]
fn a_wrong_toggle_aborts_and_block_transfer_is_refused() {
    let mut od = Od::default();
    od.0.insert(Addr::new(0x2002, 0), vec![9; 20]);
    let mut server = SdoServer::new(node());
    server
        .handle_frame(
            &mut od,
            &SdoRequest::UploadInitiate(Addr::new(0x2002, 0)).encode(node()),
        )
        .unwrap();
    let bad = SdoRequest::UploadSegment { toggle: true }.encode(node());
    let answer = server.handle_frame(&mut od, &bad).unwrap();
    assert_eq!(
        SdoResponse::decode(&answer),
        Some((
            node(),
            SdoResponse::Abort(Addr::new(0x2002, 0), AbortCode::TOGGLE)
        ))
    );
    let block = SdoRequest::Block(Addr::new(0x2002, 0)).encode(node());
    let answer = server.handle_frame(&mut od, &block).unwrap();
    assert_eq!(
        SdoResponse::decode(&answer),
        Some((
            node(),
            SdoResponse::Abort(Addr::new(0x2002, 0), AbortCode::BAD_COMMAND)
        ))
    );
    // Not its node: no answer.
    let other = SdoRequest::UploadInitiate(Addr::new(0x2002, 0)).encode(NodeId::new(6).unwrap());
    assert_eq!(server.handle_frame(&mut od, &other), None);

    // The client side: a segment with the wrong toggle aborts with 0x05030000.
    let mut client = SdoClient::new(node(), Nanos::from_millis(100));
    client.upload(Nanos::ZERO, Addr::new(0x2002, 0)).unwrap();
    let init = SdoResponse::UploadInitiate(Addr::new(0x2002, 0), Some(20)).encode(node());
    assert!(matches!(
        client.handle_frame(Nanos::ZERO, &init),
        SdoProgress::Send(_)
    ));
    let seg = SdoResponse::UploadSegment {
        toggle: true,
        data: Chunk::from_slice(&[1; 7]),
        last: false,
    }
    .encode(node());
    let SdoProgress::Failed(e, Some(abort)) = client.handle_frame(Nanos::ZERO, &seg) else {
        panic!()
    };
    assert_eq!(e.kind, SdoErrorKind::Protocol(AbortCode::TOGGLE));
    assert_eq!(
        SdoRequest::decode(&abort),
        Some((node(), SdoRequest::Abort(Addr::new(0x2002, 0), AbortCode::TOGGLE)))
    );
}

#[test]
fn every_request_and_response_round_trips() {
    let a = Addr::new(0x1A00, 3);
    let c = Chunk::from_slice(&[1, 2, 3]);
    for r in [
        SdoRequest::DownloadExpedited(a, c),
        SdoRequest::DownloadInitiate(a, Some(300)),
        SdoRequest::DownloadInitiate(a, None),
        SdoRequest::DownloadSegment {
            toggle: true,
            data: Chunk::from_slice(&[1; 7]),
            last: false,
        },
        SdoRequest::DownloadSegment {
            toggle: false,
            data: c,
            last: true,
        },
        SdoRequest::UploadInitiate(a),
        SdoRequest::UploadSegment { toggle: true },
        SdoRequest::Abort(a, AbortCode::GENERAL),
    ] {
        assert_eq!(SdoRequest::decode(&r.encode(node())), Some((node(), r)), "{r:?}");
    }
    for r in [
        SdoResponse::DownloadAck(a),
        SdoResponse::DownloadSegmentAck { toggle: true },
        SdoResponse::UploadExpedited(a, c),
        SdoResponse::UploadInitiate(a, Some(20)),
        SdoResponse::UploadSegment {
            toggle: false,
            data: c,
            last: true,
        },
        SdoResponse::Abort(a, AbortCode::NOT_MAPPABLE),
    ] {
        assert_eq!(SdoResponse::decode(&r.encode(node())), Some((node(), r)), "{r:?}");
    }
}
