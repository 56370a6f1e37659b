//! jog: the operator CLI (being written).
fn main() {}
