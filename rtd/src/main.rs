//! The `rtd` binary: command line → configuration → [`rtd::run::run`] → exit code.
//! Everything else lives in the library; see `rtd --help`.

use std::process::ExitCode;

/// The RT thread's small allocations (iceoryx2 0.10's one `Rc` per loan) come from a static pool, never from
/// malloc; any that still reaches the system allocator is counted (`DaemonStats::rt_heap_allocations`).
#[global_allocator]
static GLOBAL: rtd_rt_alloc::RtAlloc<std::alloc::System> = rtd_rt_alloc::RtAlloc::new(std::alloc::System);

fn main() -> ExitCode {
    let cli = rtd_cli_support::parse::<rtd::cli::Cli>();
    rtd::cli::init_tracing();
    cli.execute()
}
