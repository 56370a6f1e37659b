//! rtd-bridge: carries rtd's iceoryx2 services to Zenoh (being built, issue 15).

fn main() {
    let config = zenoh::Config::default();
    drop(config);
}
