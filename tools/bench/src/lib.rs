//! rtd-bench: the latency benchmark harness of rtd (issue 6).
//!
//! Each module is one measurement, run on rtd's own code: [`cost`] (the control cycle against the number
//! of joints, on a replay bus), [`wakeup`] (the daemon's periodic timer against `cyclictest`, also under
//! `stress-ng` load with `SCHED_OTHER` vs `SCHED_FIFO`), [`ipc`] (a `StateSample` over iceoryx2 vs a Unix
//! datagram socket vs UDP on loopback) and [`reaction`] (frames available → command written, over the
//! in-process bus and CAN-over-UDP), [`e2e`] (the real daemon's paths beside bare iceoryx2), [`topside`] (rtd-bridge across a network beside a plain UDP relay). [`hist`] is the statistics, [`machine`] describes the host,
//! [`report`] renders markdown, [`plot`] the PNG histograms. The binary (`src/main.rs`) is the CLI.
//!
//! It deliberately contains no control, protocol or scheduling code of its own: it drives `rtd`,
//! `rtd-can` and `rtd-joint-sim` through their public APIs, so the numbers are those of the daemon.

pub mod cost;
pub mod e2e;
pub mod hist;
pub mod ipc;
pub mod machine;
pub mod plot;
pub mod reaction;
pub mod replay;
pub mod report;
pub mod rtenv;
#[cfg(feature = "topside")]
pub mod topside;
pub mod wakeup;
