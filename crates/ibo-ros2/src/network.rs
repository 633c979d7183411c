//! Where DDS may talk: the guard every participant passes, and private network namespaces
//! for tests and manual runs.
//!
//! DDS discovery multicasts on every interface it sees. Before a [`crate::Node`] starts DDS,
//! [`check`] requires one of:
//!
//! - the process sees only `lo` (a private network namespace) and `lo` has a multicast
//!   route, as [`NAMESPACE_SETUP`] makes it; or
//! - `IBO_ROS2_NETWORK=host` is set: the explicit choice for a robot network.
//!
//! Anything else is an error, so a test or a quick manual run can never fall back to the host
//! network. [`isolated_command`] runs a program in a fresh namespace and
//! [`run_test_isolated`] lets a test re-execute itself in one.

use crate::error::{Error, Result};
use std::ffi::OsStr;
use std::process::Command;

/// Set to `host` to allow DDS on every interface (a robot network).
pub const NETWORK_VAR: &str = "IBO_ROS2_NETWORK";

/// Set to `1` by [`isolated_command`] inside the namespace it creates.
pub const ISOLATED_VAR: &str = "IBO_ROS2_NETNS";

/// The commands that make `lo` usable for DDS inside a new network namespace.
pub const NAMESPACE_SETUP: &str =
    "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo";

/// Names of the interfaces of this process's network namespace (`/proc/self/net/dev`; unlike
/// `/sys/class/net` it follows the namespace of the process, not of the sysfs mount).
pub fn interfaces() -> std::io::Result<Vec<String>> {
    let text = std::fs::read_to_string("/proc/self/net/dev")?;
    Ok(text
        .lines()
        .skip(2)
        .filter_map(|line| line.split(':').next())
        .map(|name| name.trim().to_string())
        .filter(|name| !name.is_empty())
        .collect())
}

/// True if the IPv4 routing table has 224.0.0.0/4 on `lo` (`/proc/self/net/route` lists
/// destination and mask as little-endian hex: `000000E0` and `000000F0`).
fn has_multicast_route_on_lo() -> bool {
    let Ok(text) = std::fs::read_to_string("/proc/self/net/route") else {
        return false;
    };
    text.lines().skip(1).any(|line| {
        let fields: Vec<&str> = line.split_whitespace().collect();
        fields.len() > 7 && fields[0] == "lo" && fields[1] == "000000E0" && fields[7] == "000000F0"
    })
}

/// The guard described in the [module docs](self).
pub fn check() -> Result<()> {
    match std::env::var(NETWORK_VAR) {
        Ok(value) if value == "host" => return Ok(()),
        Ok(value) => return Err(Error::NetworkSetting { var: NETWORK_VAR, value }),
        Err(_) => {}
    }
    let interfaces = interfaces().map_err(|e| Error::Dds {
        what: "network check",
        detail: format!("cannot read /proc/self/net/dev: {e}"),
    })?;
    if interfaces != ["lo"] {
        return Err(Error::HostNetwork { interfaces, var: NETWORK_VAR });
    }
    if !has_multicast_route_on_lo() {
        return Err(Error::Dds {
            what: "network check",
            detail: format!(
                "this private namespace has no multicast route on lo, so DDS discovery \
                 would find nobody; run: {NAMESPACE_SETUP}"
            ),
        });
    }
    Ok(())
}

/// `program` run through `unshare --net` in a fresh network namespace set up with
/// [`NAMESPACE_SETUP`], with [`ISOLATED_VAR`]`=1`. Add arguments with `.arg(..)`. Needs root
/// (or CAP_SYS_ADMIN); `unshare` and `ip` come from util-linux and iproute2.
pub fn isolated_command(program: impl AsRef<OsStr>) -> Command {
    let mut command = Command::new("unshare");
    command
        .args(["--net", "--", "sh", "-c"])
        .arg(format!("{NAMESPACE_SETUP} && exec \"$0\" \"$@\""))
        .arg(program)
        .env(ISOLATED_VAR, "1");
    command
}

/// For a test that talks DDS. Inside the namespace (the harness set [`ISOLATED_VAR`]) it
/// returns `true` and the test goes on; it panics if the namespace is not private after all.
/// Outside, it re-executes this test binary with `--exact test_name` in a fresh namespace
/// ([`isolated_command`]), panics unless that run passed, and returns `false`: the test then
/// returns at once.
///
/// ```no_run
/// #[test]
/// fn talks_dds() {
///     if !ibo_ros2::network::run_test_isolated("talks_dds") {
///         return;
///     }
///     // ... DDS code, inside the namespace ...
/// }
/// ```
pub fn run_test_isolated(test_name: &str) -> bool {
    if std::env::var_os(ISOLATED_VAR).is_some() {
        let seen = interfaces().expect("read /proc/self/net/dev");
        assert_eq!(seen, ["lo"], "{ISOLATED_VAR} is set but the namespace is not private");
        return true;
    }
    let exe = std::env::current_exe().expect("the test binary's path");
    let output = isolated_command(exe)
        .args(["--exact", test_name, "--nocapture", "--test-threads", "1"])
        .output()
        .unwrap_or_else(|e| panic!("cannot run `unshare` to make a network namespace: {e}"));
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success() && stdout.contains("1 passed"),
        "{test_name} inside a private network namespace failed ({}). It needs root for \
         `unshare --net`.\n--- stdout\n{stdout}\n--- stderr\n{stderr}",
        output.status
    );
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interfaces_always_include_lo() {
        assert!(interfaces().unwrap().iter().any(|name| name == "lo"));
    }
}
