//! The two network namespaces of the `netns` placement: the vehicle (`10.211.0.1`) and the topside
//! (`10.211.0.2`), joined by a veth pair, a /30 of a private range that exists only inside them. Made
//! with `ip` (iproute2, root), removed on drop (removing a namespace removes its veth end, and so the
//! pair), so every way out of the run, an error included, cleans up; namespaces left by a run that was
//! killed (their names carry its pid) are removed by the next run.
//!
//! Also the probe for `sch_netem` (tether conditions): whether `tc qdisc add … netem` works here.
//!
//! What it does not do: start processes (`super` does, with [`Netns::exec`]).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use anyhow::{Context, bail};

/// The vehicle's address on the veth pair.
pub const VEHICLE_IP: &str = "10.211.0.1";
/// The topside's address on the veth pair.
pub const TOPSIDE_IP: &str = "10.211.0.2";
/// The prefix of every namespace this tool makes.
const PREFIX: &str = "rtdbench";

fn ip(args: &[&str]) -> anyhow::Result<Output> {
    Command::new("ip")
        .args(args)
        .output()
        .context("running ip (iproute2)")
}

fn ip_ok(args: &[&str]) -> anyhow::Result<()> {
    let o = ip(args)?;
    if !o.status.success() {
        bail!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&o.stderr).trim()
        );
    }
    Ok(())
}

/// The namespace pair.
#[derive(Debug)]
pub struct Netns {
    /// The vehicle's namespace.
    pub vehicle: String,
    /// The topside's namespace.
    pub topside: String,
    /// The vehicle's veth end.
    pub vehicle_if: String,
    /// The topside's veth end.
    pub topside_if: String,
}

impl Netns {
    /// Makes the pair (root and `ip` needed).
    ///
    /// # Errors
    /// Not root, no `ip`, or a step `ip` refused (the message says which).
    pub fn create() -> anyhow::Result<Self> {
        if !nix::unistd::geteuid().is_root() {
            bail!("the netns placement needs root (ip netns add)");
        }
        remove_stale();
        let pid = std::process::id();
        let ns = Self {
            vehicle: format!("{PREFIX}v{pid}"),
            topside: format!("{PREFIX}t{pid}"),
            vehicle_if: format!("rbv{pid}"),
            topside_if: format!("rbt{pid}"),
        };
        // From here on, drop removes whatever was made.
        ip_ok(&["netns", "add", &ns.vehicle])?;
        ip_ok(&["netns", "add", &ns.topside])?;
        ip_ok(&[
            "link",
            "add",
            &ns.vehicle_if,
            "type",
            "veth",
            "peer",
            "name",
            &ns.topside_if,
        ])?;
        ip_ok(&["link", "set", &ns.vehicle_if, "netns", &ns.vehicle])?;
        ip_ok(&["link", "set", &ns.topside_if, "netns", &ns.topside])?;
        for (space, dev, addr) in [
            (&ns.vehicle, &ns.vehicle_if, VEHICLE_IP),
            (&ns.topside, &ns.topside_if, TOPSIDE_IP),
        ] {
            ip_ok(&["-n", space, "addr", "add", &format!("{addr}/30"), "dev", dev])?;
            ip_ok(&["-n", space, "link", "set", dev, "up"])?;
            ip_ok(&["-n", space, "link", "set", "lo", "up"])?;
        }
        Ok(ns)
    }

    /// `prog` to be run inside namespace `ns`.
    pub fn exec(ns: &str, prog: &Path) -> Command {
        let mut c = Command::new("ip");
        c.args(["netns", "exec", ns]).arg(prog);
        c
    }

    /// The vehicle namespace's file, for `setns(2)`.
    pub fn vehicle_path(&self) -> PathBuf {
        Path::new("/run/netns").join(&self.vehicle)
    }

    /// Whether `tc qdisc add dev <veth> root netem …` works here; `Err` says why not.
    ///
    /// # Errors
    /// The kernel has no `sch_netem`, or `tc` is missing.
    pub fn netem(&self, args: &[&str]) -> anyhow::Result<()> {
        for (space, dev) in [
            (&self.vehicle, &self.vehicle_if),
            (&self.topside, &self.topside_if),
        ] {
            let o = Command::new("ip")
                .args([
                    "netns", "exec", space, "tc", "qdisc", "add", "dev", dev, "root", "netem",
                ])
                .args(args)
                .output()
                .context("running tc (iproute2)")?;
            if !o.status.success() {
                bail!(
                    "tc qdisc add dev {dev} root netem {}: {}",
                    args.join(" "),
                    String::from_utf8_lossy(&o.stderr).trim()
                );
            }
        }
        Ok(())
    }
}

impl Drop for Netns {
    fn drop(&mut self) {
        let _ = ip(&["netns", "del", &self.vehicle]);
        let _ = ip(&["netns", "del", &self.topside]);
    }
}

/// Removes namespaces of earlier runs whose process is gone (a run killed before it could clean up).
fn remove_stale() {
    let Ok(o) = ip(&["netns", "list"]) else { return };
    for line in String::from_utf8_lossy(&o.stdout).lines() {
        let Some(name) = line.split_whitespace().next() else {
            continue;
        };
        let Some(pid) = name
            .strip_prefix(PREFIX)
            .and_then(|r| r.get(1..))
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if !Path::new("/proc").join(pid.to_string()).exists() {
            let _ = ip(&["netns", "del", name]);
        }
    }
}
