//! The conformance suite on a real SocketCAN interface: two sockets on `vcan0` (or `$RTD_VCAN_IFACE`),
//! which see each other's frames like two nodes on a bus. Runs only with `RTD_TEST_VCAN=1`, on a
//! kernel with vcan (a VM: `modprobe vcan && ip link add dev vcan0 type vcan && ip link set up vcan0`);
//! these machines have no SocketCAN, so by default it only says it is skipped.

use rtd_can::bus::conformance::{Backpressure, run_all};
use rtd_can::bus::socketcan::SocketCanBus;

#[test]
fn conformance_suite_passes_on_vcan() {
    if !rtd_test_support::opt_in(
        "RTD_TEST_VCAN",
        "conformance_suite_passes_on_vcan",
        "needs a vcan interface; CI runs it inside the SocketCAN VM (tests/vm/run.sh)",
    ) {
        return;
    }
    let iface = std::env::var("RTD_VCAN_IFACE").unwrap_or_else(|_| "vcan0".to_owned());
    let open = || SocketCanBus::open(&iface).unwrap_or_else(|e| panic!("{e}"));
    run_all(Backpressure::ReceiverMayDrop, || (open(), open()));
}
