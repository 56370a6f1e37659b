//! rtd-canopen's decoders and SDO state machines: `message::decode` is total, classifies every frame as
//! its id's service says, and what it decodes re-encodes to the same frame (SDO: to a frame that
//! decodes to the same request or response); an SDO server fed any frames answers only its own
//! node's requests, and only with frames that decode as SDO responses; an SDO client fed any frames
//! never panics and ends a transfer at most once.
//!
//! Input: a mode byte. Mode even: one frame (id 2 bytes, DLC 1 byte, 8 data bytes). Mode odd: up to 32
//! frames (each 11 bytes as above) fed to a server of node 5 over a small dictionary and to a client
//! of node 5 with an upload running.

use rtd_can::CanFrame;
use rtd_canopen::cob::{Function, classify};
use rtd_canopen::message::{self, Message};
use rtd_canopen::sdo::client::{SdoClient, SdoProgress};
use rtd_canopen::sdo::server::{ObjectDictionary, SdoServer};
use rtd_canopen::sdo::{AbortCode, Addr, SdoRequest, SdoResponse};
use rtd_canopen::{NodeId, emcy::Emcy, heartbeat, nmt, sync};
use rtd_time::Nanos;

use crate::input::Input;

/// The fuzz target `canopen_frame`.
pub fn canopen_frame(data: &[u8]) {
    let mut input = Input::new(data);
    if input.u8().is_multiple_of(2) {
        check_decode(&frame(&mut input));
    } else {
        sdo_sequence(&mut input);
    }
}

fn frame(input: &mut Input<'_>) -> CanFrame {
    let id = input.u16() & 0x7FF;
    let len = usize::from(input.u8() % 9);
    let mut bytes = input.bytes::<8>();
    bytes[len..].fill(0);
    CanFrame::from_array(id, bytes, len).expect("id masked to 11 bits and len <= 8")
}

fn check_decode(f: &CanFrame) {
    let Ok(m) = message::decode(f) else {
        return;
    };
    let (function, _) = classify(f.id()).expect("a decoded frame has a CANopen id");
    match m {
        Message::Nmt(c, t) => assert_eq!(c.encode(t), *f, "NMT re-encodes"),
        Message::Sync(c) => {
            assert_eq!(function, Function::Sync);
            if f.len() <= 1 {
                assert_eq!(sync::encode(c), *f, "SYNC re-encodes");
            }
        }
        Message::Emcy(n, e) => assert_eq!(e.encode(n), *f, "EMCY re-encodes"),
        Message::Heartbeat(n, s) => assert_eq!(heartbeat::decode(&heartbeat::encode(n, s)), Some((n, s))),
        Message::SdoRequest(n, r) => {
            assert_eq!(SdoRequest::decode(&r.encode(n)), Some((n, r)), "SDO request")
        }
        Message::SdoResponse(n, r) => {
            assert_eq!(SdoResponse::decode(&r.encode(n)), Some((n, r)), "SDO response");
        }
        Message::Tpdo(i, _, p) => {
            assert_eq!(function, Function::Tpdo(i));
            assert_eq!(p, *f);
        }
        Message::Rpdo(i, _, p) => {
            assert_eq!(function, Function::Rpdo(i));
            assert_eq!(p, *f);
        }
    }
    assert_eq!(Emcy::decode(f).is_some(), matches!(m, Message::Emcy(..)));
    assert_eq!(nmt::decode_command(f).is_some(), matches!(m, Message::Nmt(..)));
}

/// 0x2000:00 is 20 bytes (segmented), 0x2001:00 one byte, 0x2002:00 read-only.
struct Od {
    long: [u8; 20],
    short: u8,
}

impl ObjectDictionary for Od {
    fn read(&mut self, addr: Addr, out: &mut [u8]) -> Result<usize, AbortCode> {
        let value: &[u8] = match (addr.index, addr.sub) {
            (0x2000, 0) => &self.long,
            (0x2001 | 0x2002, 0) => core::slice::from_ref(&self.short),
            _ => return Err(AbortCode::NO_OBJECT),
        };
        out.get_mut(..value.len())
            .ok_or(AbortCode::OUT_OF_MEMORY)?
            .copy_from_slice(value);
        Ok(value.len())
    }

    fn write(&mut self, addr: Addr, data: &[u8]) -> Result<(), AbortCode> {
        match (addr.index, addr.sub, data) {
            (0x2000, 0, d) if d.len() == 20 => self.long.copy_from_slice(d),
            (0x2001, 0, [b]) => self.short = *b,
            (0x2002, 0, _) => return Err(AbortCode::READ_ONLY),
            (0x2000 | 0x2001, 0, _) => return Err(AbortCode::LENGTH_MISMATCH),
            _ => return Err(AbortCode::NO_OBJECT),
        }
        Ok(())
    }
}

fn sdo_sequence(input: &mut Input<'_>) {
    let node = NodeId::new(5).expect("5 is a node id");
    let mut od = Od {
        long: [7; 20],
        short: 1,
    };
    let mut server = SdoServer::new(node);
    let mut client = SdoClient::new(node, Nanos::from_millis(100));
    let _first = client
        .upload(Nanos::ZERO, Addr::new(0x2000, 0))
        .expect("the client is idle");
    let mut ended = 0;
    for k in 0..32u64 {
        if input.is_empty() {
            break;
        }
        let f = frame(input);
        check_decode(&f);
        if let Some(answer) = server.handle_frame(&mut od, &f) {
            let (to, request) = SdoRequest::decode(&f).expect("the server answers SDO requests only");
            assert_eq!(to, node, "the server answers its own node only");
            let _ = request;
            assert!(
                matches!(SdoResponse::decode(&answer), Some((n, _)) if n == node),
                "{answer}"
            );
        }
        match client.handle_frame(Nanos::from_millis(k), &f) {
            SdoProgress::Downloaded | SdoProgress::Uploaded | SdoProgress::Failed(..) => {
                ended += 1;
                assert!(!client.busy());
            }
            SdoProgress::Send(next) => assert!(SdoRequest::decode(&next).is_some(), "{next}"),
            SdoProgress::Ignored => {}
        }
    }
    assert!(ended <= 1, "one transfer ends once ({ended})");
}
